#pragma once
/// @file curve.h
/// CurveZMQ keys (docs/SERVER.md "Transport security"): generation and key files. A key is 40 Z85
/// characters. A secret-key file holds `secret-key = Z85` (and, for reference, `public-key = Z85`);
/// a public-key file or an allow-list holds one Z85 public key per line; `#` starts a comment.
/// Host only.

#include <filesystem>
#include <string>
#include <vector>

namespace vx::net {

struct CurveKeyPair {
    std::string publicKey;  ///< Z85, 40 characters
    std::string secretKey;  ///< Z85, 40 characters
};

/// Whether this libzmq was built with CurveZMQ (zmq_has("curve")).
bool curveAvailable();
/// A fresh key pair. Throws std::runtime_error without CurveZMQ.
CurveKeyPair generateCurveKeyPair();
/// The public key of a secret key. Throws std::invalid_argument for a malformed key.
std::string curvePublicKey(const std::string& secretKey);

/// Writes `<base>.key` (the secret key, mode 0600) and `<base>.pub`. Throws std::runtime_error.
void writeKeyFiles(const std::filesystem::path& base, const CurveKeyPair& keys);
/// The secret key of a `.key` file. Throws std::invalid_argument naming the file.
std::string readSecretKeyFile(const std::filesystem::path& file);
/// The keys of a public-key file or an allow-list (one per line). Throws std::invalid_argument.
std::vector<std::string> readPublicKeys(const std::filesystem::path& file);
/// A key given on the command line: 40 Z85 characters as they are, else the first key of a file.
std::string publicKeyArgument(const std::string& keyOrFile);

}  // namespace vx::net
