#include "server/tls.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>

#include <openssl/err.h>
#include <openssl/pem.h>
#include <openssl/ssl.h>
#include <openssl/x509.h>

namespace lensroom::server {
namespace {

// The reason of the newest OpenSSL error on this thread (and the queue cleared).
std::string opensslWhy() {
  unsigned long e = 0, last = 0;
  while ((e = ERR_get_error()) != 0) last = e;
  if (last == 0) return "no PEM data";
  const char* r = ERR_reason_error_string(last);
  return r ? r : "OpenSSL error " + std::to_string(last);
}

// Opens `path` for reading or throws naming the member and the OS's reason.
std::unique_ptr<BIO, decltype(&BIO_free)> openPem(const char* member, const std::string& path) {
  if (path.empty()) throw ConfigError(std::string(member) + ": must name a PEM file");
  FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr)
    throw ConfigError(std::string(member) + ": cannot read " + path + ": " + std::strerror(errno));
  std::unique_ptr<BIO, decltype(&BIO_free)> bio(BIO_new_fp(f, BIO_CLOSE), &BIO_free);
  if (!bio) {
    std::fclose(f);
    throw ConfigError(std::string(member) + ": cannot read " + path);
  }
  return bio;
}

// A pass-phrase callback that gives none: an encrypted key is refused, never prompted for on a
// server's terminal.
int noPassphrase(char*, int, int, void*) {
  return -1;
}

}  // namespace

void checkTlsFiles(const ServerConfig& c) {
  if (c.tlsCert.empty() && c.tlsKey.empty()) return;
  if (c.tlsCert.empty())
    throw ConfigError("/tls/cert: missing (tls needs a certificate and its key)");
  if (c.tlsKey.empty())
    throw ConfigError("/tls/key: missing (tls needs a certificate and its key)");
  ERR_clear_error();
  auto certBio = openPem("/tls/cert", c.tlsCert);
  std::unique_ptr<X509, decltype(&X509_free)> cert(
      PEM_read_bio_X509(certBio.get(), nullptr, noPassphrase, nullptr), &X509_free);
  if (!cert)
    throw ConfigError("/tls/cert: " + c.tlsCert + " is not a PEM certificate (" + opensslWhy() +
                      ")");
  auto keyBio = openPem("/tls/key", c.tlsKey);
  std::unique_ptr<EVP_PKEY, decltype(&EVP_PKEY_free)> key(
      PEM_read_bio_PrivateKey(keyBio.get(), nullptr, noPassphrase, nullptr), &EVP_PKEY_free);
  if (!key) {
    throw ConfigError("/tls/key: " + c.tlsKey + " is not an unencrypted PEM private key (" +
                      opensslWhy() + ")");
  }
  if (X509_check_private_key(cert.get(), key.get()) != 1) {
    ERR_clear_error();
    throw ConfigError("/tls/key: " + c.tlsKey + " is not the key of the certificate " + c.tlsCert +
                      " (/tls/cert)");
  }
}

}  // namespace lensroom::server
