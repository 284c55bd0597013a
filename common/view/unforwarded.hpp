#pragma once
// What the bridge did not forward on a topic (samples of writers not admitted, samples lost
// before it, samples it could not serialise), as the line it logs and sends its clients, only
// when a count changed since the last line. No DDS code (the counts are passed in).
#include <cstdint>
#include <optional>
#include <string>

namespace tsmpc::view {

class Unforwarded {
 public:
  // `foreign_means`: what became of the writers' samples not admitted ("not forwarded", or "by the
  // recorder: ..." for the loop topics, which the recorder admits). nullopt: nothing changed.
  std::optional<std::string> report(const std::string& topic, uint64_t foreign, uint64_t lost, uint64_t failures,
                                    const char* foreign_means);

 private:
  uint64_t foreign_ = 0, lost_ = 0, failures_ = 0;
};

}  // namespace tsmpc::view
