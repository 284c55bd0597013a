// proc::write_file_replacing: a regular file is replaced whole (through PATH.tmp), anything else
// (a FIFO here, standing in for /dev/null or /dev/stdout) is written in place and stays what it is.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <future>
#include <sstream>
#include <stdexcept>
#include <string>

#include "proc/files.hpp"

namespace fs = std::filesystem;
using tsmpc::proc::write_file_replacing;

namespace {

struct Dir {
  fs::path path = fs::temp_directory_path() / ("tsmpc-files-" + std::to_string(::getpid()));
  Dir() { fs::create_directories(path); }
  ~Dir() { fs::remove_all(path); }
};

std::string read(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

TEST(Files, ARegularFileIsReplacedWholeAndNoTemporaryIsLeft) {
  Dir d;
  const fs::path out = d.path / "out.csv";
  write_file_replacing(out, "a,b\n1,2\n");
  EXPECT_EQ(read(out), "a,b\n1,2\n");
  write_file_replacing(out, std::string("x\0y", 3));
  EXPECT_EQ(read(out), std::string("x\0y", 3));
  EXPECT_FALSE(fs::exists(d.path / "out.csv.tmp"));
  EXPECT_TRUE(fs::is_regular_file(out));
}

// A rename over a FIFO (or over /dev/null, as root) would replace it with a regular file.
TEST(Files, AFifoIsWrittenInPlaceAndStaysAFifo) {
  Dir d;
  const fs::path fifo = d.path / "pipe", link = d.path / "stdout-like";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  fs::create_symlink(fifo, link);
  for (const fs::path& target : {fifo, link}) {
    auto got = std::async(std::launch::async, [&] { return read(fifo); });  // opening blocks until the writer opens
    write_file_replacing(target, "through the pipe\n");
    EXPECT_EQ(got.get(), "through the pipe\n") << target;
    EXPECT_TRUE(fs::is_fifo(fs::symlink_status(fifo))) << target << " replaced the FIFO";
    EXPECT_FALSE(fs::exists(d.path / (target.filename().string() + ".tmp"))) << target;
  }
  EXPECT_TRUE(fs::is_symlink(fs::symlink_status(link)));
}

TEST(Files, AnUnwritablePathIsRefusedByName) {
  Dir d;
  const fs::path out = d.path / "no-such-dir" / "out.csv";
  try {
    write_file_replacing(out, "x");
    ADD_FAILURE() << "accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(out.string() + ": cannot write"), std::string::npos) << e.what();
  }
}

}  // namespace
