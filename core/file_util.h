#pragma once

#include <string>

namespace alper {

// Whole file as a string; throws alper::Error naming the file when it cannot
// be read.
std::string ReadTextFile(const std::string& path);
// Writes `content` to `path.tmp.<pid>` then renames it over `path`: readers see
// the old or the new file, never half of one. Creates parent folders.
void WriteFileAtomic(const std::string& path, const std::string& content);
// Throws alper::Error "<path>: file not found" unless `path` is a regular file.
void RequireFile(const std::string& path);

}  // namespace alper
