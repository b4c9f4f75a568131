#pragma once

#include <string>

namespace alper {

// Lower-case hex SHA-256 of a file (OpenSSL); throws alper::Error naming the
// file when it cannot be read.
std::string Sha256File(const std::string& path);
std::string Sha256(const std::string& bytes);

}  // namespace alper
