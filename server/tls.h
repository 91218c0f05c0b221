#pragma once
// The TLS certificate and key of a config, checked before libwebsockets sees them: lws only logs
// why it cannot load them and then fails to create its context, which reads as "cannot listen".
#include "server/config.h"

namespace lensroom::server {

// With tls configured: the certificate file is a readable PEM certificate (chain), the key file
// a readable, unencrypted PEM private key, and the key belongs to the certificate. Throws
// ConfigError "/tls/cert: ..." or "/tls/key: ..." naming the file and what is wrong. Without
// tls: nothing.
void checkTlsFiles(const ServerConfig& c);

}  // namespace lensroom::server
