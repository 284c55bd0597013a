// tsmpc-launch up --engine podman|docker: each service of the compose file runs as the engine's
// CLI in the foreground (`<engine> run --rm ...`), supervised like a native service (restart,
// depends_on, stop signal and grace, exit-with, ps). This file is the pure part: which argv a
// service becomes, and which container keys can be honoured. docs/launch.md, "Containers".
#pragma once

#include "compose.hpp"

#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace tsmpc::launch {

enum class Engine { Native, Podman, Docker };

// "native", "podman", "docker"; anything else -> ComposeError naming the value.
Engine parse_engine(std::string_view text);
// The CLI's program name ("podman", "docker"); "" for Native.
std::string engine_program(Engine engine);

struct ContainerRun {
  Engine engine = Engine::Podman;
  std::string name;                 // the container's name, unique per start
  std::string image;                // overrides the service's `image` when not empty
  std::vector<std::string> labels;  // KEY=VALUE (what the launcher's clean-up finds them by)
  // Set by the launcher itself (e.g. TSMPC_DEPLOYMENT): added after the service's environment
  // unless the service sets the variable.
  std::vector<std::pair<std::string, std::string>> env;
};

// A bind mount of `volumes` (short syntax HOST:CONTAINER[:MODE]), HOST made absolute.
struct Bind {
  std::string source, target, mode;  // mode empty when not given
};
// The service's bind mounts; throws ComposeError for a named or anonymous volume or bad syntax.
// Like Docker Compose, `up` creates a missing HOST directory (podman would refuse to start).
std::vector<Bind> binds(const Service& s, const Project& project);

// The engine argv that runs `s` of `project` in the foreground:
//   <engine> run --rm --name NAME [--label L] [--network M] [--ipc M] --stop-signal SIG
//     --stop-timeout S --sig-proxy=true [-w DIR] [-v HOST:CONTAINER[:MODE]] [-e K=V]
//     [--entrypoint E0] IMAGE [E1.. ] COMMAND...
// Relative host paths of volumes resolve against the compose file's directory. Throws
// ComposeError (the launcher exits 2) for what cannot be honoured: no image, a network_mode
// other than host/none/bridge (no compose networks are made), ipc other than
// host/private/shareable, named volumes, bad volume syntax, a relative working_dir.
std::vector<std::string> container_argv(const Service& s, const Project& project,
                                        const ContainerRun& run);

// The label every container of `project` carries (what events and the clean-up filter on).
std::string project_label(const std::string& project);

// Streams, one line each, the names of `project`'s containers as they start, from `since` (Unix
// seconds; earlier starts are replayed, so nothing between the subscription and a start is lost).
// The engines forward signals only to a running container: the supervisor holds a service's stop
// signal until its container's start is seen here.
std::vector<std::string> start_events_argv(Engine engine, const std::string& project, long long since);

// Removes the named containers, running or not, without waiting (their grace is over): for
// the launcher's way out, so that an engine CLI killed before its `--rm` did its work leaves
// no container behind.
std::vector<std::string> remove_argv(Engine engine, const std::vector<std::string>& names);

}  // namespace tsmpc::launch
