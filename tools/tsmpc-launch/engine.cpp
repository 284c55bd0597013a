#include "engine.hpp"

#include <algorithm>
#include <cstdlib>
#include <filesystem>

namespace tsmpc::launch {

namespace {

[[noreturn]] void fail(const Service& s, const std::string& what) {
  throw ComposeError("service '" + s.name + "': " + what);
}

// Compose's values that the engines spell the same way; other modes (service:X, container:X,
// or none given, which means the project's own network) need what the launcher does not make.
const std::vector<std::string> kNetworkModes = {"host", "none", "bridge"};
const std::vector<std::string> kIpcModes = {"host", "private", "shareable"};

bool one_of(const std::string& v, const std::vector<std::string>& allowed) {
  return std::find(allowed.begin(), allowed.end(), v) != allowed.end();
}

std::string joined(const std::vector<std::string>& v) {
  std::string out;
  for (const auto& e : v) out += (out.empty() ? "" : ", ") + e;
  return out;
}

}  // namespace

Engine parse_engine(std::string_view text) {
  if (text == "native") return Engine::Native;
  if (text == "podman") return Engine::Podman;
  if (text == "docker") return Engine::Docker;
  throw ComposeError("--engine must be native, podman or docker, not '" + std::string(text) + "'");
}

std::string engine_program(Engine engine) {
  switch (engine) {
    case Engine::Native: return "";
    case Engine::Podman: return "podman";
    case Engine::Docker: return "docker";
  }
  return "";
}

std::vector<Bind> binds(const Service& s, const Project& project) {
  if (!s.volume_error.empty()) fail(s, s.volume_error);
  std::vector<Bind> out;
  for (const auto& v : s.volumes) {
    std::vector<std::string> parts;
    for (std::size_t from = 0;;) {
      const auto colon = v.find(':', from);
      parts.push_back(v.substr(from, colon == std::string::npos ? std::string::npos : colon - from));
      if (colon == std::string::npos) break;
      from = colon + 1;
    }
    if (parts.size() < 2 || parts.size() > 3 || parts[0].empty() || parts[1].empty())
      fail(s, "volume '" + v + "': expected HOST:CONTAINER[:MODE] (anonymous volumes are not implemented)");
    std::string src = parts[0];
    if (src[0] == '~') {
      const char* home = std::getenv("HOME");
      if (home == nullptr || *home == '\0') fail(s, "volume '" + v + "': '~' but HOME is not set");
      src = home + src.substr(1);
    } else if (src[0] != '/' && src[0] != '.') {
      fail(s, "volume '" + v + "': named volumes are not implemented (give a host path: /abs, ./rel or ../rel)");
    }
    std::filesystem::path p = src;
    if (p.is_relative()) p = project.dir / p;  // Compose: relative to the compose file's directory
    if (parts[1][0] != '/') fail(s, "volume '" + v + "': the container path must be absolute");
    out.push_back({p.lexically_normal().string(), parts[1], parts.size() == 3 ? parts[2] : ""});
  }
  return out;
}

std::vector<std::string> container_argv(const Service& s, const Project& project, const ContainerRun& run) {
  const std::string program = engine_program(run.engine);
  if (program.empty()) throw ComposeError("container_argv: the native engine runs no containers");
  const std::string image = run.image.empty() ? s.image : run.image;
  if (image.empty()) fail(s, "no 'image' (and no --image given): the " + program + " engine needs one");
  if (!one_of(s.network_mode, kNetworkModes))
    fail(s, s.network_mode.empty()
                ? "no network_mode: the " + program + " engine runs only network_mode " + joined(kNetworkModes) +
                      " (tsmpc-launch makes no compose networks)"
                : "network_mode '" + s.network_mode + "' cannot be honoured by the " + program +
                      " engine (only " + joined(kNetworkModes) + ")");
  if (!s.ipc.empty() && !one_of(s.ipc, kIpcModes))
    fail(s, "ipc '" + s.ipc + "' cannot be honoured by the " + program + " engine (only " + joined(kIpcModes) + ")");
  if (!s.container_working_dir.empty() && s.container_working_dir[0] != '/')
    fail(s, "working_dir '" + s.container_working_dir + "' must be absolute inside a container");

  std::vector<std::string> a = {program, "run", "--rm", "--name", run.name};
  for (const auto& l : run.labels) a.insert(a.end(), {"--label", l});
  a.insert(a.end(), {"--network", s.network_mode});
  if (!s.ipc.empty()) a.insert(a.end(), {"--ipc", s.ipc});
  // The supervisor signals the CLI; the CLI hands the signal to the service (pid 1 in there).
  // --stop-signal/--stop-timeout: what an `<engine> stop` from outside does, the same.
  const auto grace_s = (s.stop_grace_period.count() + 999) / 1000;
  const std::string sig = s.stop_signal_name.rfind("SIG", 0) == 0 ? s.stop_signal_name : std::to_string(s.stop_signal);
  a.insert(a.end(), {"--stop-signal", sig, "--stop-timeout", std::to_string(grace_s),
                     "--sig-proxy=true"});
  if (!s.container_working_dir.empty()) a.insert(a.end(), {"-w", s.container_working_dir});
  for (const auto& b : binds(s, project))
    a.insert(a.end(), {"-v", b.source + ":" + b.target + (b.mode.empty() ? "" : ":" + b.mode)});
  for (const auto& [k, v] : s.environment) a.insert(a.end(), {"-e", k + "=" + v});
  for (const auto& [k, v] : run.env) {
    const bool set_by_service = std::any_of(s.environment.begin(), s.environment.end(),
                                            [&](const auto& e) { return e.first == k; });
    if (!set_by_service) a.insert(a.end(), {"-e", k + "=" + v});
  }
  // docker's --entrypoint takes one program; its arguments go after the image (podman alike).
  if (!s.entrypoint.empty()) a.insert(a.end(), {"--entrypoint", s.entrypoint.front()});
  a.push_back(image);
  if (!s.entrypoint.empty()) a.insert(a.end(), s.entrypoint.begin() + 1, s.entrypoint.end());
  a.insert(a.end(), s.command.begin(), s.command.end());
  return a;
}

std::string project_label(const std::string& project) { return "io.tsmpc.launch.project=" + project; }

std::vector<std::string> start_events_argv(Engine engine, const std::string& project, long long since) {
  return {engine_program(engine), "events", "--since", std::to_string(since), "--filter",
          "label=" + project_label(project), "--filter", "event=start", "--format",
          engine == Engine::Docker ? "{{.Actor.Attributes.name}}" : "{{.Name}}"};
}

std::vector<std::string> remove_argv(Engine engine, const std::vector<std::string>& names) {
  std::vector<std::string> a = {engine_program(engine), "rm", "-f"};
  // podman: no stop timeout, and no error for a container its --rm already removed.
  if (engine == Engine::Podman) a.insert(a.end(), {"-t", "0", "-i"});
  a.insert(a.end(), names.begin(), names.end());
  return a;
}

}  // namespace tsmpc::launch
