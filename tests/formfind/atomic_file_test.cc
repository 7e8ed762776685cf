#include "formfind/atomic_file.h"

#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

namespace tensegrity {
namespace {

namespace fs = std::filesystem;

class ScratchDirectory {
 public:
  ScratchDirectory() {
    const auto* test = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = fs::temp_directory_path() /
            ("tensegrity_atomic_file_" + std::string(test->name()) + "_" + std::to_string(::getpid()));
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~ScratchDirectory() {
    std::error_code ignored;
    fs::permissions(path_, fs::perms::owner_all, fs::perm_options::add, ignored);
    fs::remove_all(path_, ignored);
  }
  const fs::path& path() const { return path_; }
  std::string File(const std::string& name) const { return (path_ / name).string(); }
  // Names of the entries in the directory.
  std::vector<std::string> Entries() const {
    std::vector<std::string> names;
    for (const auto& entry : fs::directory_iterator(path_)) names.push_back(entry.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
  }

 private:
  fs::path path_;
};

void WritePlain(const std::string& path, const std::string& contents) {
  std::ofstream out(path, std::ios::binary);
  out << contents;
}

std::string RuntimeErrorMessage(const std::string& path, const std::string& contents) {
  try {
    WriteFileAtomically(path, contents);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  ADD_FAILURE() << "WriteFileAtomically(" << path << ") did not throw";
  return "";
}

TEST(AtomicFile, WritesANewFileAndLeavesNoTemporaryBehind) {
  ScratchDirectory dir;
  const std::string contents = std::string("line one\n") + '\0' + "binary\xff\n";
  WriteFileAtomically(dir.File("out.json"), contents);
  EXPECT_EQ(ReadFile(dir.File("out.json")), contents);
  EXPECT_EQ(dir.Entries(), std::vector<std::string>{"out.json"});
}

TEST(AtomicFile, ReplacesAnExistingFileKeepingItsPermissions) {
  ScratchDirectory dir;
  const std::string path = dir.File("model.json");
  WritePlain(path, "old contents that are longer than the new ones\n");
  ASSERT_EQ(::chmod(path.c_str(), 0640), 0);
  WriteFileAtomically(path, "new\n");
  EXPECT_EQ(ReadFile(path), "new\n");
  struct stat info {};
  ASSERT_EQ(::stat(path.c_str(), &info), 0);
  EXPECT_EQ(info.st_mode & 07777, 0640u);
  EXPECT_EQ(dir.Entries(), std::vector<std::string>{"model.json"});
}

TEST(AtomicFile, WritesAnEmptyFileAndABareFileNameInTheWorkingDirectory) {
  ScratchDirectory dir;
  const fs::path before = fs::current_path();
  fs::current_path(dir.path());
  WriteFileAtomically("bare.txt", "");
  fs::current_path(before);
  EXPECT_TRUE(fs::exists(dir.path() / "bare.txt"));
  EXPECT_EQ(ReadFile(dir.File("bare.txt")), "");
}

TEST(AtomicFile, FailsWhenTheDirectoryDoesNotExist) {
  ScratchDirectory dir;
  const std::string path = dir.File("missing/out.json");
  const std::string message = RuntimeErrorMessage(path, "x");
  EXPECT_NE(message.find(path), std::string::npos) << message;
  EXPECT_NE(message.find("No such file or directory"), std::string::npos) << message;
}

TEST(AtomicFile, FailsWhenThePathIsADirectoryAndLeavesItUntouched) {
  ScratchDirectory dir;
  fs::create_directory(dir.path() / "target");
  WritePlain(dir.File("target/inside.txt"), "kept");
  const std::string message = RuntimeErrorMessage(dir.File("target"), "x");
  EXPECT_NE(message.find(dir.File("target")), std::string::npos) << message;
  EXPECT_NE(message.find("directory"), std::string::npos) << message;
  EXPECT_EQ(ReadFile(dir.File("target/inside.txt")), "kept");
  EXPECT_EQ(dir.Entries(), std::vector<std::string>{"target"});
  // A path ending in a slash names a directory too.
  EXPECT_NE(RuntimeErrorMessage(dir.File("target") + "/", "x").find("directory"), std::string::npos);
}

TEST(AtomicFile, FailureInTheMiddleOfTheWriteLeavesTheOldFileUntouched) {
  // Limit the size of files this process may write (applies to root too): the write of the
  // temporary file fails with EFBIG after the temporary exists and the old file is still there.
  ScratchDirectory dir;
  const std::string path = dir.File("result.json");
  WritePlain(path, "old");
  struct rlimit old_limit {};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &old_limit), 0);
  struct rlimit small = old_limit;
  small.rlim_cur = 16;
  auto* old_handler = ::signal(SIGXFSZ, SIG_IGN);
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  std::string message;
  try {
    WriteFileAtomically(path, std::string(4096, 'n'));
  } catch (const std::runtime_error& e) {
    message = e.what();
  }
  ::setrlimit(RLIMIT_FSIZE, &old_limit);
  ::signal(SIGXFSZ, old_handler);
  EXPECT_NE(message.find(path), std::string::npos) << message;
  EXPECT_NE(message.find("File too large"), std::string::npos) << message;
  EXPECT_NE(message.find("unchanged"), std::string::npos) << message;
  EXPECT_EQ(ReadFile(path), "old");
  EXPECT_EQ(dir.Entries(), std::vector<std::string>{"result.json"});
}

TEST(AtomicFile, FailureInAReadOnlyDirectoryLeavesTheOldFileUntouched) {
  if (::geteuid() == 0) GTEST_SKIP() << "root ignores directory permissions; the write-size test covers this path";
  ScratchDirectory dir;
  const std::string path = dir.File("result.json");
  WritePlain(path, "old");
  fs::permissions(dir.path(), fs::perms::owner_read | fs::perms::owner_exec);
  const std::string message = RuntimeErrorMessage(path, "new");
  fs::permissions(dir.path(), fs::perms::owner_all);
  EXPECT_NE(message.find(path), std::string::npos) << message;
  EXPECT_NE(message.find("Permission denied"), std::string::npos) << message;
  EXPECT_EQ(ReadFile(path), "old");
  EXPECT_EQ(dir.Entries(), std::vector<std::string>{"result.json"});
}

TEST(AtomicFile, ReadFileNamesThePathAndTheReason) {
  ScratchDirectory dir;
  try {
    ReadFile(dir.File("absent.yaml"));
    FAIL() << "did not throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(dir.File("absent.yaml") + "': No such file or directory"), std::string::npos)
        << e.what();
  }
  try {
    ReadFile(dir.path().string());
    FAIL() << "did not throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("is a directory"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace tensegrity
