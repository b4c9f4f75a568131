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

// One writer at a time in a folder: an exclusive lock (flock) on
// DIR/.alper.lock, held while the object lives. A second writer, in this
// process or another, is refused at once with an error naming the folder,
// `what` it is (e.g. "campaign") and the holder's pid; the lock goes with
// the process however it ends (kill -9 included). Creates the folder.
class FolderLock {
 public:
  FolderLock(const std::string& dir, const std::string& what);
  ~FolderLock();
  FolderLock(const FolderLock&) = delete;
  FolderLock& operator=(const FolderLock&) = delete;

 private:
  int fd_ = -1;
};

}  // namespace alper
