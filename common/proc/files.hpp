#pragma once
// Writing an output file so that a reader never sees half of it.
#include <filesystem>
#include <string_view>

namespace tsmpc::proc {

/// Writes `text` to `path`: into PATH.tmp, then renamed over PATH, so a reader sees the old file or
/// the whole new one. A path that exists and is not a regular file (/dev/null, /dev/stdout, a FIFO)
/// is written in place instead: a rename over it would replace the device or pipe with a file
/// (as root, `--out /dev/null` would break /dev/null for every process of the machine). Throws
/// std::runtime_error naming the path.
void write_file_replacing(const std::filesystem::path& path, std::string_view text);

}  // namespace tsmpc::proc
