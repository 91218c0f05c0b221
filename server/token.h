#pragma once
// Tokens: how they are made, kept and compared. The session keeps only each token's SHA-256, and a
// presented token is compared against every user's digest in constant time, so neither the
// config's hashes nor the timing of a refusal tells an attacker anything about a token.
#include <optional>
#include <string>
#include <string_view>

namespace lensroom::server {

// 128 bits from OpenSSL's RAND_bytes, as 32 lowercase hex characters.
std::string generateToken();
// SHA-256 of the token, 32 raw bytes.
std::string tokenDigest(std::string_view token);
// Lowercase hex of raw bytes (a digest as a config's "token_sha256" writes it: `printf %s TOKEN |
// sha256sum`), and the inverse (nullopt unless exactly 64 hex digits).
std::string toHex(std::string_view raw);
std::optional<std::string> fromHex64(std::string_view hex);
// Constant-time equality of two digests of equal length (CRYPTO_memcmp).
bool sameDigest(std::string_view a, std::string_view b);

}  // namespace lensroom::server
