#include "vx/net/curve.h"

#include <fstream>
#include <stdexcept>

#include <sys/stat.h>
#include <zmq.h>

namespace vx::net {

namespace {

bool isZ85Key(const std::string& s) {
    if (s.size() != 40) return false;
    static const std::string alphabet =
        "0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ.-:+=^!/*?&<>()[]{}@%$#";
    return s.find_first_not_of(alphabet) == std::string::npos;
}

std::string trim(const std::string& s) {
    const auto a = s.find_first_not_of(" \t\r\n");
    if (a == std::string::npos) return {};
    const auto b = s.find_last_not_of(" \t\r\n");
    return s.substr(a, b - a + 1);
}

/// The lines of a key file without comments and blanks; "name = value" lines keep both parts.
std::vector<std::string> keyLines(const std::filesystem::path& file) {
    std::ifstream in(file);
    if (!in) throw std::invalid_argument(file.string() + ": cannot open the key file");
    std::vector<std::string> out;
    std::string line;
    while (std::getline(in, line)) {
        // Z85 has '#' in its alphabet: a comment starts only at the beginning of a line.
        const std::string t = trim(line);
        if (t.empty() || (t.front() == '#' && !isZ85Key(t))) continue;
        out.push_back(t);
    }
    return out;
}

}  // namespace

bool curveAvailable() { return zmq_has("curve") != 0; }

CurveKeyPair generateCurveKeyPair() {
    if (!curveAvailable()) throw std::runtime_error("this libzmq was built without CurveZMQ");
    char pub[41], sec[41];
    if (zmq_curve_keypair(pub, sec) != 0) throw std::runtime_error("zmq_curve_keypair failed");
    return {std::string(pub, 40), std::string(sec, 40)};
}

std::string curvePublicKey(const std::string& secretKey) {
    if (!isZ85Key(secretKey)) throw std::invalid_argument("a CurveZMQ key is 40 Z85 characters");
    char pub[41];
    if (zmq_curve_public(pub, secretKey.c_str()) != 0)
        throw std::invalid_argument("not a CurveZMQ secret key (or no CurveZMQ in this libzmq)");
    return std::string(pub, 40);
}

void writeKeyFiles(const std::filesystem::path& base, const CurveKeyPair& keys) {
    const std::filesystem::path secretFile = base.string() + ".key";
    const std::filesystem::path publicFile = base.string() + ".pub";
    {
        // Created 0600 before anything is written, so the secret is never world-readable.
        const mode_t old = ::umask(077);
        std::ofstream out(secretFile, std::ios::trunc);
        ::umask(old);
        if (!out) throw std::runtime_error("cannot write " + secretFile.string());
        out << "# voxcast CurveZMQ secret key: keep it private (voxcast serve --curve-secret)\n"
            << "public-key = " << keys.publicKey << "\n"
            << "secret-key = " << keys.secretKey << "\n";
        if (!out) throw std::runtime_error("cannot write " + secretFile.string());
    }
    ::chmod(secretFile.c_str(), 0600);
    std::ofstream pub(publicFile, std::ios::trunc);
    pub << "# voxcast CurveZMQ public key (give it to clients, or add it to an allow-list)\n"
        << keys.publicKey << "\n";
    if (!pub) throw std::runtime_error("cannot write " + publicFile.string());
}

std::string readSecretKeyFile(const std::filesystem::path& file) {
    for (const std::string& line : keyLines(file)) {
        const auto eq = line.find('=');
        if (eq == std::string::npos) continue;
        if (trim(line.substr(0, eq)) != "secret-key") continue;
        const std::string key = trim(line.substr(eq + 1));
        if (!isZ85Key(key))
            throw std::invalid_argument(file.string() + ": secret-key is not 40 Z85 characters");
        return key;
    }
    throw std::invalid_argument(file.string() + ": no 'secret-key = …' line (make one with voxcast keygen)");
}

std::vector<std::string> readPublicKeys(const std::filesystem::path& file) {
    std::vector<std::string> out;
    for (const std::string& line : keyLines(file)) {
        std::string key = line;
        const auto eq = line.find('=');
        if (eq != std::string::npos && trim(line.substr(0, eq)) == "public-key")
            key = trim(line.substr(eq + 1));
        if (!isZ85Key(key))
            throw std::invalid_argument(file.string() + ": '" + line +
                                        "' is not a public key (40 Z85 characters)");
        out.push_back(key);
    }
    return out;
}

std::string publicKeyArgument(const std::string& keyOrFile) {
    if (isZ85Key(keyOrFile) && !std::filesystem::exists(keyOrFile)) return keyOrFile;
    const auto keys = readPublicKeys(keyOrFile);
    if (keys.empty()) throw std::invalid_argument(keyOrFile + ": no public key in the file");
    return keys.front();
}

}  // namespace vx::net
