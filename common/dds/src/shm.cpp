#include <tsmpc/dds/shm.hpp>

#include <dirent.h>
#include <sys/stat.h>

#include <cctype>
#include <fstream>

namespace tsmpc::dds::shm {

std::set<std::string> paths_held() {
  std::set<std::string> held;
  std::error_code ec;
  if (DIR* d = ::opendir("/proc")) {
    while (dirent* e = ::readdir(d)) {
      if (!std::isdigit(static_cast<unsigned char>(e->d_name[0]))) continue;
      const std::string base = std::string("/proc/") + e->d_name;
      for (const auto& fd : std::filesystem::directory_iterator(base + "/fd", ec)) {
        std::error_code ec2;
        const auto target = std::filesystem::read_symlink(fd.path(), ec2);
        if (!ec2) held.insert(target.string());
      }
      std::ifstream maps(base + "/maps");
      std::string line;
      while (std::getline(maps, line)) {
        const auto slash = line.find('/');
        if (slash != std::string::npos) held.insert(line.substr(slash));
      }
    }
    ::closedir(d);
  }
  return held;
}

int remove_unheld(const std::vector<std::filesystem::path>& candidates) {
  if (candidates.empty()) return 0;
  const std::set<std::string> held = paths_held();
  int removed = 0;
  std::error_code ec;
  for (const auto& p : candidates)
    if (held.count(p.string()) == 0 && std::filesystem::remove(p, ec)) ++removed;
  return removed;
}

std::vector<std::filesystem::path> files_since(std::chrono::system_clock::time_point since,
                                               const std::filesystem::path& dir) {
  std::vector<std::filesystem::path> out;
  std::error_code ec;
  const auto since_s = std::chrono::duration_cast<std::chrono::seconds>(since.time_since_epoch()).count();
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("fastrtps_", 0) != 0 && name.rfind("fast_datasharing_", 0) != 0 && name.rfind("sem.fastrtps_", 0) != 0)
      continue;
    struct stat st {};
    if (::lstat(e.path().c_str(), &st) != 0 || !S_ISREG(st.st_mode)) continue;
    if (st.st_ctime < since_s) continue;
    out.push_back(e.path());
  }
  return out;
}

std::vector<std::filesystem::path> domain_port_files(int domain, const std::filesystem::path& dir) {
  std::vector<std::filesystem::path> out;
  std::error_code ec;
  const int first = 7400 + 250 * domain;  // RTPS default port mapping: a domain's ports
  for (int port = first; port < first + 250; ++port) {
    const std::string n = std::to_string(port);
    for (const auto& p : {dir / ("fastrtps_port" + n), dir / ("sem.fastrtps_port" + n + "_mutex")})
      if (std::filesystem::exists(p, ec)) out.push_back(p);
  }
  return out;
}

}  // namespace tsmpc::dds::shm
