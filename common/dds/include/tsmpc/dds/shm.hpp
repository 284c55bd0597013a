#pragma once
// Fast DDS shared-memory files (/dev/shm) that no process holds any more. A process that dies
// without closing its participant (SIGKILL, an abort) leaves its port files behind
// (fastrtps_portN, sem.fastrtps_portN_mutex) and Fast DDS 2.9's `fastdds shm clean` does not
// remove port files that have no lock file. A file is "held" while a live process has it open
// (/proc/PID/fd) or mapped (/proc/PID/maps); only files nobody holds are ever removed.
// No DDS entity is involved: the launcher uses this without linking Fast DDS.
#include <chrono>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

namespace tsmpc::dds::shm {

// Every path some live process has open or mapped (a snapshot of /proc).
std::set<std::string> paths_held();
// Removes the candidates nobody holds; returns how many it removed.
int remove_unheld(const std::vector<std::filesystem::path>& candidates);
// Fast DDS files in `dir` (fastrtps_*, sem.fastrtps_*, fast_datasharing_*) changed at or after `since`.
std::vector<std::filesystem::path> files_since(std::chrono::system_clock::time_point since,
                                               const std::filesystem::path& dir = "/dev/shm");
// The port files of one DDS domain that exist in `dir`: segments and their named mutexes for the
// domain's 250 ports (7400 + 250 domain ...), i.e. what only that domain's participants use.
std::vector<std::filesystem::path> domain_port_files(int domain, const std::filesystem::path& dir = "/dev/shm");

}  // namespace tsmpc::dds::shm
