// Whole-file reading and crash-safe writing, for model, forces and result files.
#pragma once

#include <string>

namespace tensegrity {

// Replaces the file at `path` with `contents` so that a reader (or a crash) sees either the old
// file or the complete new one, never a partial write: writes a temporary file in the same
// directory (created with mode 0666 less the umask, or with the old file's permission bits when
// it replaces one), fsyncs it, renames it over `path` and fsyncs the directory. A symbolic link
// at `path` is replaced by a regular file, not followed.
// Throws std::runtime_error naming the path, the step that failed and the errno text (directory
// missing or not writable, disk full, `path` is a directory, ...). On failure the temporary file
// is removed and an existing file at `path` is left untouched.
void WriteFileAtomically(const std::string& path, const std::string& contents);

// The whole content of the file at `path`, bytes as they are.
// Throws std::runtime_error naming the path and the reason (errno text, or "is a directory")
// when it cannot be opened or read.
std::string ReadFile(const std::string& path);

}  // namespace tensegrity
