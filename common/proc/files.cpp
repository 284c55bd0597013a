#include "proc/files.hpp"

#include <cerrno>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string>
#include <system_error>

namespace tsmpc::proc {

namespace {

void write_to(const std::filesystem::path& file, std::string_view text, const std::filesystem::path& named) {
  std::ofstream f(file, std::ios::binary | std::ios::trunc);
  if (!f) throw std::runtime_error(named.string() + ": cannot write (" + std::strerror(errno) + ")");
  f.write(text.data(), static_cast<std::streamsize>(text.size()));
  if (!f.flush()) throw std::runtime_error(named.string() + ": write failed");
}

}  // namespace

void write_file_replacing(const std::filesystem::path& path, std::string_view text) {
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);  // follows symlinks: /dev/stdout -> /proc/self/fd/1
  if (!ec && std::filesystem::exists(st) && !std::filesystem::is_regular_file(st)) {
    write_to(path, text, path);
    return;
  }
  std::filesystem::path tmp = path;
  tmp += ".tmp";
  write_to(tmp, text, path);
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    const std::string why = ec.message();
    std::filesystem::remove(tmp, ec);
    throw std::runtime_error(path.string() + ": cannot replace it with its new content (" + why + ")");
  }
}

}  // namespace tsmpc::proc
