#include "formfind/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>

namespace tensegrity {
namespace {

std::string ErrnoText(int error) { return std::strerror(error); }

[[noreturn]] void FailWrite(const std::string& path, const std::string& step, int error) {
  throw std::runtime_error("cannot write '" + path + "': " + step + ": " + ErrnoText(error) +
                           "; the existing file (if any) is unchanged");
}

// The directory holding `path` ("." for a bare file name) and the file's base name.
void SplitPath(const std::string& path, std::string* directory, std::string* base) {
  const std::size_t slash = path.find_last_of('/');
  if (slash == std::string::npos) {
    *directory = ".";
    *base = path;
  } else {
    *directory = slash == 0 ? "/" : path.substr(0, slash);
    *base = path.substr(slash + 1);
  }
}

// Closes fd (once) and removes the temporary file unless released.
class TemporaryFile {
 public:
  TemporaryFile(int fd, std::string name) : fd_(fd), name_(std::move(name)) {}
  TemporaryFile(const TemporaryFile&) = delete;
  TemporaryFile& operator=(const TemporaryFile&) = delete;
  ~TemporaryFile() {
    if (fd_ >= 0) ::close(fd_);
    if (!released_) ::unlink(name_.c_str());
  }
  int fd() const { return fd_; }
  const std::string& name() const { return name_; }
  // Closes the descriptor; returns 0 or the errno of a failed close.
  int Close() {
    const int result = ::close(fd_);
    fd_ = -1;
    return result == 0 ? 0 : errno;
  }
  void Release() { released_ = true; }

 private:
  int fd_;
  std::string name_;
  bool released_ = false;
};

}  // namespace

void WriteFileAtomically(const std::string& path, const std::string& contents) {
  if (path.empty()) throw std::runtime_error("cannot write a file with an empty path");
  std::string directory, base;
  SplitPath(path, &directory, &base);
  if (base.empty()) {
    throw std::runtime_error("cannot write '" + path + "': the path names a directory, not a file");
  }

  // Keep the permission bits of a file being replaced; refuse a directory before any work.
  struct stat old_stat {};
  const bool replaces_file = ::lstat(path.c_str(), &old_stat) == 0;
  if (replaces_file && S_ISDIR(old_stat.st_mode)) {
    throw std::runtime_error("cannot write '" + path + "': it is a directory, not a file; nothing was changed");
  }

  // Create the temporary beside the target (rename is atomic only within one file system).
  static std::atomic<unsigned> counter{0};
  std::random_device entropy;
  int fd = -1;
  std::string temporary_name;
  for (int attempt = 0; attempt < 100 && fd < 0; ++attempt) {
    temporary_name = directory + "/." + base + ".tmp." + std::to_string(::getpid()) + "." +
                     std::to_string(counter++) + "." + std::to_string(entropy() % 1000000);
    fd = ::open(temporary_name.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd < 0 && errno != EEXIST) {
      FailWrite(path, "cannot create a temporary file in directory '" + directory + "'", errno);
    }
  }
  if (fd < 0) FailWrite(path, "cannot find a free temporary file name in '" + directory + "'", EEXIST);
  TemporaryFile temporary(fd, temporary_name);

  if (replaces_file && S_ISREG(old_stat.st_mode)) {
    if (::fchmod(temporary.fd(), old_stat.st_mode & 07777) != 0) {
      FailWrite(path, "cannot copy the old file's permissions to the temporary file", errno);
    }
  }

  const char* data = contents.data();
  std::size_t left = contents.size();
  while (left > 0) {
    const ssize_t written = ::write(temporary.fd(), data, left);
    if (written < 0) {
      if (errno == EINTR) continue;
      FailWrite(path, "cannot write temporary file '" + temporary.name() + "'", errno);
    }
    data += written;
    left -= static_cast<std::size_t>(written);
  }
  if (::fsync(temporary.fd()) != 0) {
    FailWrite(path, "cannot flush temporary file '" + temporary.name() + "' to disk", errno);
  }
  if (const int error = temporary.Close(); error != 0) {
    FailWrite(path, "cannot close temporary file '" + temporary.name() + "'", error);
  }
  if (::rename(temporary.name().c_str(), path.c_str()) != 0) {
    FailWrite(path, "cannot rename temporary file '" + temporary.name() + "' over it", errno);
  }
  temporary.Release();

  // Make the rename itself durable. The new file is complete and in place whatever happens here,
  // so a file system that cannot fsync a directory is not an error.
  const int directory_fd = ::open(directory.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (directory_fd >= 0) {
    ::fsync(directory_fd);
    ::close(directory_fd);
  }
}

std::string ReadFile(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    throw std::runtime_error("cannot read '" + path + "': " + ErrnoText(errno));
  }
  struct stat info {};
  if (::fstat(fd, &info) == 0 && S_ISDIR(info.st_mode)) {
    ::close(fd);
    throw std::runtime_error("cannot read '" + path + "': it is a directory, not a file");
  }
  std::string contents;
  char buffer[1 << 16];
  while (true) {
    const ssize_t got = ::read(fd, buffer, sizeof buffer);
    if (got < 0) {
      if (errno == EINTR) continue;
      const int error = errno;
      ::close(fd);
      throw std::runtime_error("cannot read '" + path + "': " + ErrnoText(error));
    }
    if (got == 0) break;
    contents.append(buffer, static_cast<std::size_t>(got));
  }
  ::close(fd);
  return contents;
}

}  // namespace tensegrity
