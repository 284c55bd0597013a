#include "compose.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cctype>
#include <csignal>
#include <fstream>
#include <functional>
#include <set>
#include <sstream>

#include "deploy/deployment.hpp"

extern char** environ;

namespace tsmpc::launch {
namespace {

using YAML::Node;

[[noreturn]] void fail(const std::string& what) { throw ComposeError(what); }

bool is_var_start(char c) { return std::isalpha(static_cast<unsigned char>(c)) || c == '_'; }
bool is_var_char(char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; }

// Index of the '}' closing the '${' whose body starts at `from`, honouring nested ${...}.
std::size_t matching_brace(std::string_view s, std::size_t from) {
  int depth = 1;
  for (std::size_t i = from; i < s.size(); ++i) {
    if (s[i] == '$' && i + 1 < s.size() && s[i + 1] == '$') {
      ++i;
    } else if (s[i] == '$' && i + 1 < s.size() && s[i + 1] == '{') {
      ++depth;
      ++i;
    } else if (s[i] == '}') {
      if (--depth == 0) return i;
    }
  }
  return std::string_view::npos;
}

const std::set<std::string, std::less<>> kImplementedKeys = {
    "command", "entrypoint", "environment", "depends_on", "restart",
    "profiles", "working_dir", "stop_signal", "stop_grace_period"};
const std::set<std::string, std::less<>> kContainerKeys = {
    "image", "build", "network_mode", "ipc", "container_name", "volumes", "init"};
const std::set<std::string, std::less<>> kEngineKeys = {"image", "network_mode", "ipc", "volumes"};

using KeyUses = std::vector<std::pair<std::string, std::vector<std::string>>>;

struct Context {
  const Env& env;
  Project& project;
  std::string where;  // for messages: "service 'plant'"
  KeyUses* container_keys = nullptr;  // container-only key -> services using it

  std::string str(const Node& n, std::string_view key) const {
    if (!n.IsScalar()) fail(where + ": '" + std::string(key) + "' must be a string");
    return interpolate(n.Scalar(), env, &project.warnings);
  }
  std::vector<std::string> list(const Node& n, std::string_view key) const {
    if (n.IsNull()) return {};
    if (!n.IsSequence()) fail(where + ": '" + std::string(key) + "' must be a list");
    std::vector<std::string> out;
    for (const auto& e : n) out.push_back(str(e, key));
    return out;
  }
  // `command` / `entrypoint`: a string split shell-like, or a list.
  std::vector<std::string> argv(const Node& n, std::string_view key) const {
    if (n.IsNull()) return {};
    if (n.IsScalar()) {
      try {
        return split_command(str(n, key));
      } catch (const ComposeError& e) {
        fail(where + ": '" + std::string(key) + "': " + e.what());
      }
    }
    return list(n, key);
  }
};

// YAML merge keys (<<: *anchor), which yaml-cpp 0.7 does not resolve: explicit keys win.
Node resolve_merge(const Node& m) {
  if (!m.IsMap()) return m;
  bool has_merge = false;
  for (const auto& kv : m) has_merge = has_merge || kv.first.Scalar() == "<<";
  if (!has_merge) return m;
  Node out(YAML::NodeType::Map);
  std::set<std::string> seen;
  for (const auto& kv : m) {
    if (kv.first.Scalar() == "<<") continue;
    out[kv.first.Scalar()] = kv.second;
    seen.insert(kv.first.Scalar());
  }
  auto merge_from = [&](const Node& src) {
    if (!src.IsMap()) fail("merge key '<<' must refer to a mapping");
    Node flat = resolve_merge(src);
    for (const auto& kv : flat) {
      if (seen.insert(kv.first.Scalar()).second) out[kv.first.Scalar()] = kv.second;
    }
  };
  for (const auto& kv : m) {
    if (kv.first.Scalar() != "<<") continue;
    if (kv.second.IsSequence()) {
      for (const auto& e : kv.second) merge_from(e);
    } else {
      merge_from(kv.second);
    }
  }
  return out;
}

void parse_restart(Service& s, const std::string& value, const std::string& where) {
  if (value == "no") {
    s.restart = RestartPolicy::No;
  } else if (value == "always" || value == "unless-stopped") {
    s.restart = RestartPolicy::Always;
  } else if (value == "on-failure") {
    s.restart = RestartPolicy::OnFailure;
  } else if (value.rfind("on-failure:", 0) == 0) {
    const std::string n = value.substr(11);
    if (n.empty() || !std::all_of(n.begin(), n.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); }) || n.size() > 6)
      fail(where + ": bad restart value '" + value + "' (expected on-failure:N with N >= 0)");
    s.restart = RestartPolicy::OnFailure;
    s.max_restarts = std::stoi(n);
  } else {
    fail(where + ": bad restart value '" + value +
         "' (expected no, always, on-failure, on-failure:N or unless-stopped)");
  }
}

void parse_environment(Service& s, const Node& n, const Context& ctx) {
  auto set = [&](const std::string& k, const std::string& v) {
    auto it = std::find_if(s.environment.begin(), s.environment.end(),
                           [&](const auto& p) { return p.first == k; });
    if (it != s.environment.end()) it->second = v; else s.environment.emplace_back(k, v);
  };
  if (n.IsNull()) return;
  if (n.IsMap()) {
    for (const auto& kv : n) {
      const std::string key = kv.first.Scalar();
      if (kv.second.IsNull()) {  // `KEY:` without value: taken from the launcher's environment
        if (auto it = ctx.env.find(key); it != ctx.env.end()) set(key, it->second);
      } else {
        set(key, ctx.str(kv.second, "environment"));
      }
    }
  } else if (n.IsSequence()) {
    for (const auto& e : n) {
      const std::string item = ctx.str(e, "environment");
      const auto eq = item.find('=');
      if (eq == std::string::npos) {
        if (auto it = ctx.env.find(item); it != ctx.env.end()) set(item, it->second);
      } else {
        set(item.substr(0, eq), item.substr(eq + 1));
      }
    }
  } else {
    fail(ctx.where + ": 'environment' must be a map or a list of KEY=VALUE");
  }
}

void parse_depends_on(Service& s, const Node& n, const Context& ctx,
                      std::vector<std::string>& optional_deps) {
  if (n.IsNull()) return;
  if (n.IsSequence()) {
    for (const auto& e : n) s.depends_on.push_back({ctx.str(e, "depends_on"), DependCondition::Started});
    return;
  }
  if (!n.IsMap()) fail(ctx.where + ": 'depends_on' must be a list or a map");
  for (const auto& kv : n) {
    Dependency d{kv.first.Scalar(), DependCondition::Started};
    bool required = true;
    if (kv.second.IsMap()) {
      for (const auto& opt : kv.second) {
        const std::string k = opt.first.Scalar();
        if (k == "condition") {
          const std::string c = ctx.str(opt.second, "condition");
          if (c == "service_started") {
            d.condition = DependCondition::Started;
          } else if (c == "service_completed_successfully") {
            d.condition = DependCondition::CompletedSuccessfully;
          } else if (c == "service_healthy") {
            d.condition = DependCondition::Started;
            ctx.project.warnings.push_back(
                ctx.where + ": depends_on '" + d.service +
                "' condition service_healthy is not implemented by tsmpc-launch (no healthchecks); "
                "treated as service_started");
          } else {
            fail(ctx.where + ": depends_on '" + d.service + "': bad condition '" + c + "'");
          }
        } else if (k == "required") {
          required = opt.second.as<bool>();
        } else if (k == "restart") {
          ctx.project.infos.push_back(ctx.where + ": depends_on '" + d.service +
                                      "' key 'restart' ignored natively");
        } else {
          ctx.project.warnings.push_back("unknown key '" + k + "' in depends_on '" + d.service +
                                         "' of " + ctx.where + " is not implemented by tsmpc-launch");
        }
      }
    } else if (!kv.second.IsNull()) {
      fail(ctx.where + ": depends_on '" + d.service + "' must be a map");
    }
    if (!required) optional_deps.push_back(d.service);
    s.depends_on.push_back(d);
  }
}

Service parse_service(const std::string& name, const Node& raw, std::size_t index,
                      const Context& top, std::vector<std::string>& optional_deps) {
  Context ctx{top.env, top.project, "service '" + name + "'", top.container_keys};
  if (!raw.IsMap()) fail(ctx.where + " must be a mapping");
  const Node n = resolve_merge(raw);
  Service s;
  s.name = name;
  s.file_index = index;
  for (const auto& kv : n) {
    const std::string key = kv.first.Scalar();
    const Node& v = kv.second;
    if (key == "command") {
      s.command = ctx.argv(v, key);
    } else if (key == "entrypoint") {
      s.entrypoint = ctx.argv(v, key);
    } else if (key == "environment") {
      parse_environment(s, v, ctx);
    } else if (key == "depends_on") {
      parse_depends_on(s, v, ctx, optional_deps);
    } else if (key == "restart") {
      parse_restart(s, ctx.str(v, key), ctx.where);
    } else if (key == "profiles") {
      s.profiles = ctx.list(v, key);
    } else if (key == "working_dir") {
      s.container_working_dir = ctx.str(v, key);
      const std::filesystem::path wd = s.container_working_dir;
      s.working_dir = wd.is_absolute() ? wd : top.project.dir / wd;
    } else if (key == "stop_signal") {
      try {
        s.stop_signal = parse_signal(ctx.str(v, key));
      } catch (const ComposeError& e) {
        fail(ctx.where + ": " + e.what());
      }
      s.stop_signal_name = signal_name(s.stop_signal);
    } else if (key == "stop_grace_period") {
      try {
        s.stop_grace_period = parse_duration(ctx.str(v, key));
      } catch (const ComposeError& e) {
        fail(ctx.where + ": " + e.what());
      }
    } else if (kContainerKeys.count(key) != 0) {
      if (key == "image") s.image = ctx.str(v, key);
      if (key == "network_mode") s.network_mode = ctx.str(v, key);
      if (key == "ipc") s.ipc = ctx.str(v, key);
      if (key == "volumes") {  // natively ignored: only a container run refuses what it cannot read
        for (const auto& e : v) {
          if (e.IsScalar()) s.volumes.push_back(ctx.str(e, key));
          else s.volume_error = "'volumes': only the short syntax HOST:CONTAINER[:MODE] is implemented";
        }
        if (!v.IsSequence()) s.volume_error = "'volumes' must be a list";
      }
      auto it = std::find_if(top.container_keys->begin(), top.container_keys->end(),
                             [&](const auto& u) { return u.first == key; });
      if (it == top.container_keys->end()) {
        top.container_keys->push_back({key, {}});
        it = top.container_keys->end() - 1;
      }
      it->second.push_back(name);
    } else if (key.rfind("x-", 0) == 0) {
      // extension: accepted silently
    } else {
      top.project.warnings.push_back("unknown key '" + key + "' in service '" + name +
                                     "' is not implemented by tsmpc-launch");
    }
  }
  if (s.argv().empty()) fail(ctx.where + " has neither 'command' nor 'entrypoint'");
  return s;
}

// Kahn's algorithm, ties broken by file order. `services` is in file order.
std::vector<std::size_t> topo_order(const std::vector<Service>& services) {
  std::map<std::string, std::size_t, std::less<>> idx;
  for (std::size_t i = 0; i < services.size(); ++i) idx[services[i].name] = i;
  std::vector<int> missing(services.size(), 0);
  std::vector<std::vector<std::size_t>> dependents(services.size());
  for (std::size_t i = 0; i < services.size(); ++i) {
    for (const auto& d : services[i].depends_on) {
      auto it = idx.find(d.service);
      if (it == idx.end()) continue;
      ++missing[i];
      dependents[it->second].push_back(i);
    }
  }
  std::set<std::size_t> ready;
  for (std::size_t i = 0; i < services.size(); ++i)
    if (missing[i] == 0) ready.insert(i);
  std::vector<std::size_t> order;
  while (!ready.empty()) {
    const std::size_t i = *ready.begin();
    ready.erase(ready.begin());
    order.push_back(i);
    for (auto j : dependents[i])
      if (--missing[j] == 0) ready.insert(j);
  }
  if (order.size() == services.size()) return order;

  // A cycle: walk dependencies from a service left over until one repeats.
  std::vector<std::size_t> path;
  std::vector<int> pos(services.size(), -1);
  std::size_t cur = 0;
  while (missing[cur] == 0) ++cur;
  while (pos[cur] < 0) {
    pos[cur] = static_cast<int>(path.size());
    path.push_back(cur);
    for (const auto& d : services[cur].depends_on) {
      auto it = idx.find(d.service);
      if (it != idx.end() && missing[it->second] != 0) {
        cur = it->second;
        break;
      }
    }
  }
  std::string cycle;
  for (std::size_t k = static_cast<std::size_t>(pos[cur]); k < path.size(); ++k)
    cycle += services[path[k]].name + " -> ";
  cycle += services[cur].name;
  fail("dependency cycle: " + cycle);
}

// The environment with the .env file of dir under it (the environment wins over .env).
Env with_dotenv(Env env, const std::filesystem::path& dir) {
  std::ifstream dotenv(dir / ".env");
  std::string line;
  while (std::getline(dotenv, line)) {
    if (line.empty() || line[0] == '#') continue;
    const auto eq = line.find('=');
    if (eq == std::string::npos) continue;
    std::string value = line.substr(eq + 1);
    if (value.size() >= 2 && (value.front() == '"' || value.front() == '\'') && value.back() == value.front())
      value = value.substr(1, value.size() - 2);
    env.emplace(line.substr(0, eq), value);
  }
  return env;
}

// The top-level keys other than the services (name, x-tsmpc-exit-with); returns the services node.
Node top_level(const Node& root, Context& top, Project& project) {
  Node services_node;
  for (const auto& kv : root) {
    const std::string key = kv.first.Scalar();
    if (key == "name") {
      project.name = top.str(kv.second, key);
    } else if (key == "services") {
      services_node = kv.second;
    } else if (key == "x-tsmpc-exit-with") {
      project.exit_with = top.str(kv.second, key);
    } else if (key == "x-tsmpc-regions") {
      if (!kv.second.IsMap() || !kv.second["system"]) fail("x-tsmpc-regions must be a mapping with a 'system' key");
      project.regions_system = top.str(kv.second["system"], "x-tsmpc-regions.system");
    } else if (key.rfind("x-", 0) == 0) {
      // extension: accepted silently
    } else {
      project.warnings.push_back("unknown top-level key '" + key + "' is not implemented by tsmpc-launch");
    }
  }
  if (!services_node || !services_node.IsMap() || services_node.size() == 0)
    fail("the compose file has no 'services' mapping");
  return services_node;
}

// One info line per container-only key the run does not use, naming the services that set it.
void note_container_keys(const KeyUses& container_keys, bool containers, Project& project) {
  for (const auto& [key, users] : container_keys) {
    // The container runner (engine.hpp) uses these; it builds no images and names containers itself.
    if (containers && kEngineKeys.count(key) != 0) continue;
    std::string list;
    for (const auto& u : users) list += (list.empty() ? "" : ", ") + u;
    project.infos.push_back("key '" + key + "' " +
                            (containers ? "is not used by the container runner"
                                        : "applies to containers only; ignored natively") +
                            " (" + (users.size() == 1 ? "service " : "services ") + list + ")");
  }
}

// The services the profiles enable (--profile list plus COMPOSE_PROFILES), with their
// dependencies on disabled services dropped where optional (a failure otherwise); the others go
// to project.disabled.
std::vector<Service> enabled_services(const std::vector<Service>& all, const LoadOptions& options, const Env& env,
                                      std::map<std::string, std::vector<std::string>>& optional_deps,
                                      Project& project) {
  std::set<std::string, std::less<>> selected(options.profiles.begin(), options.profiles.end());
  if (auto it = env.find("COMPOSE_PROFILES"); it != env.end()) {
    std::stringstream ss(it->second);
    std::string p;
    while (std::getline(ss, p, ','))
      if (!p.empty()) selected.insert(p);
  }
  // A profile no service has is a typo (`--profile standy`): refused with the file's profiles,
  // where docker compose would run the default deployment without a word.
  std::set<std::string, std::less<>> known;
  for (const auto& s : all) known.insert(s.profiles.begin(), s.profiles.end());
  for (const auto& p : selected)
    if (p != "*" && known.count(p) == 0) {
      std::string list;
      for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
      const bool from_env = std::find(options.profiles.begin(), options.profiles.end(), p) == options.profiles.end();
      fail(std::string(from_env ? "COMPOSE_PROFILES" : "--profile") + " " + p + ": no service has this profile (" +
           (list.empty() ? std::string("the file has no profiles") : "profiles: " + list) + ")");
    }
  auto enabled = [&](const Service& s) {
    if (s.profiles.empty() || selected.count("*") != 0) return true;
    return std::any_of(s.profiles.begin(), s.profiles.end(),
                       [&](const std::string& p) { return selected.count(p) != 0; });
  };
  std::vector<Service> chosen;
  std::set<std::string, std::less<>> chosen_names;
  for (const auto& s : all) {
    if (enabled(s)) {
      chosen_names.insert(s.name);
      chosen.push_back(s);
    } else {
      project.disabled.push_back(s.name);
    }
  }
  for (auto& s : chosen) {
    const auto& opt = optional_deps[s.name];
    std::vector<Dependency> kept;
    for (const auto& d : s.depends_on) {
      if (chosen_names.count(d.service) != 0) {
        kept.push_back(d);
      } else if (std::find(opt.begin(), opt.end(), d.service) == opt.end()) {
        fail("service '" + s.name + "' depends on '" + d.service + "', which is not enabled by the selected profiles");
      }
    }
    s.depends_on = kept;
  }
  return chosen;
}

void check_service_name(const std::string& name) {
  if (name.empty() || !std::all_of(name.begin(), name.end(), [](char c) {
        return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.';
      }))
    fail("invalid service name '" + name + "' (allowed: letters, digits, '_', '-', '.')");
}

// The regions of the per-region services: the vertices of x-tsmpc-regions.system's model, asked once.
int project_regions(Project& project, const LoadOptions& options) {
  if (project.regions > 0) return project.regions;
  if (project.regions_system.empty())
    fail("per-region services (x-tsmpc-per-region) need the top-level key x-tsmpc-regions: {system: FILE}");
  if (!options.regions_of) fail("per-region services: no reader of the model of " + project.regions_system);
  int v = 0;
  try {
    v = options.regions_of(project.regions_system);
  } catch (const std::exception& e) {
    fail("x-tsmpc-regions.system '" + project.regions_system + "': " + e.what());
  }
  if (v < 1 || v > deploy::kMaxRegions)
    fail("x-tsmpc-regions.system '" + project.regions_system + "': " + std::to_string(v) + " regions, not 1.." +
         std::to_string(deploy::kMaxRegions));
  return project.regions = v;
}

// The interpolation environment of region r's instance of a per-region service.
Env region_env(const Env& env, const Node& per, int r, const std::string& where) {
  Env out = env;
  out["TSMPC_REGION"] = std::to_string(r);
  const Node vars = per["variables"];
  if (!vars) return out;
  if (!vars.IsMap()) fail(where + ": x-tsmpc-per-region.variables must be a mapping");
  for (const auto& kv : vars) {
    const std::string k = kv.first.Scalar();
    out.erase(k);
    if (const auto it = env.find(kv.second.Scalar() + std::to_string(r)); it != env.end()) out[k] = it->second;
  }
  return out;
}

// The services of one entry of `services`: the service, or a per-region service's instances
// (recorded in `instances` under the name as written).
void add_services(const std::string& name, const Node& raw, std::size_t& index, Context& top, const LoadOptions& options,
                  std::vector<Service>& all, std::map<std::string, std::vector<std::string>>& optional_deps,
                  std::map<std::string, std::vector<std::string>>& instances) {
  check_service_name(name);
  const Node per = raw.IsMap() ? resolve_merge(raw)["x-tsmpc-per-region"] : Node();
  if (!per) {
    all.push_back(parse_service(name, raw, index++, top, optional_deps[name]));
    return;
  }
  const std::string where = "service '" + name + "'";
  if (!per.IsMap() || !per["name"]) fail(where + ": x-tsmpc-per-region must be a mapping with a 'name' key");
  const int v = project_regions(top.project, options);
  for (int r = 1; r <= v; ++r) {
    const Env env = region_env(top.env, per, r, where);
    Context ctx{env, top.project, where, top.container_keys};
    const std::string inst = ctx.str(per["name"], "x-tsmpc-per-region.name");
    check_service_name(inst);
    if (std::find(instances[name].begin(), instances[name].end(), inst) != instances[name].end())
      fail(where + ": x-tsmpc-per-region.name '" + inst + "' is the same for two regions (use ${TSMPC_REGION})");
    Service s = parse_service(inst, raw, index++, ctx, optional_deps[inst]);
    s.per_region_of = name;
    s.region = r;
    all.push_back(std::move(s));
    instances[name].push_back(inst);
  }
}

// Dependencies on a per-region service become dependencies on each of its instances.
void expand_dependencies(std::vector<Service>& all, std::map<std::string, std::vector<std::string>>& optional_deps,
                         const std::map<std::string, std::vector<std::string>>& instances) {
  for (auto& s : all) {
    std::vector<Dependency> deps;
    for (const auto& d : s.depends_on) {
      const auto it = instances.find(d.service);
      if (it == instances.end()) {
        deps.push_back(d);
        continue;
      }
      for (const auto& i : it->second) deps.push_back({i, d.condition});
      auto& opt = optional_deps[s.name];
      if (std::find(opt.begin(), opt.end(), d.service) != opt.end()) opt.insert(opt.end(), it->second.begin(), it->second.end());
    }
    s.depends_on = std::move(deps);
  }
}

Project load(const Node& root, const std::filesystem::path& file, const std::filesystem::path& dir,
             const LoadOptions& options) {
  Project project;
  project.file = file;
  project.dir = dir;
  const Env env = options.read_dotenv && !dir.empty() ? with_dotenv(options.env, dir) : options.env;
  if (!root.IsMap()) fail("the compose file must be a mapping with a 'services' key");
  KeyUses container_keys;
  Context top{env, project, "top level", &container_keys};
  const Node services_node = top_level(root, top, project);

  std::vector<Service> all;
  std::map<std::string, std::vector<std::string>> optional_deps, instances;
  std::size_t index = 0;
  for (const auto& kv : services_node)
    add_services(kv.first.Scalar(), kv.second, index, top, options, all, optional_deps, instances);
  expand_dependencies(all, optional_deps, instances);
  note_container_keys(container_keys, options.containers, project);
  std::set<std::string, std::less<>> names;
  for (const auto& s : all) names.insert(s.name);
  for (const auto& s : all)
    for (const auto& d : s.depends_on)
      if (names.count(d.service) == 0)
        fail("service '" + s.name + "' depends on unknown service '" + d.service + "'");
  (void)topo_order(all);  // cycle check over the whole file, whatever the profiles

  const std::vector<Service> chosen = enabled_services(all, options, env, optional_deps, project);
  for (auto i : topo_order(chosen)) project.services.push_back(chosen[i]);
  if (!project.exit_with.empty() && project.find(project.exit_with) == nullptr)
    fail("x-tsmpc-exit-with names service '" + project.exit_with + "', which is not defined or not enabled");
  return project;
}

}  // namespace

std::vector<std::string> Service::argv() const {
  std::vector<std::string> out = entrypoint;
  out.insert(out.end(), command.begin(), command.end());
  return out;
}

std::string Service::restart_string() const {
  switch (restart) {
    case RestartPolicy::No: return "no";
    case RestartPolicy::Always: return "always";
    case RestartPolicy::OnFailure:
      return max_restarts < 0 ? "on-failure" : "on-failure:" + std::to_string(max_restarts);
  }
  return "no";
}

const Service* Project::find(std::string_view service) const {
  for (const auto& s : services)
    if (s.name == service) return &s;
  return nullptr;
}

Env current_environment() {
  Env env;
  for (char** e = environ; e != nullptr && *e != nullptr; ++e) {
    std::string_view kv(*e);
    const auto eq = kv.find('=');
    if (eq == std::string_view::npos) continue;
    env.emplace(std::string(kv.substr(0, eq)), std::string(kv.substr(eq + 1)));
  }
  return env;
}

std::string interpolate(std::string_view s, const Env& env, std::vector<std::string>* warnings) {
  std::string out;
  out.reserve(s.size());
  auto lookup = [&](const std::string& name) -> const std::string* {
    auto it = env.find(name);
    return it == env.end() ? nullptr : &it->second;
  };
  auto unset_warning = [&](const std::string& name) {
    if (warnings == nullptr) return;
    std::string w = "the '" + name + "' variable is not set; defaulting to a blank string";
    if (std::find(warnings->begin(), warnings->end(), w) == warnings->end()) warnings->push_back(w);
  };
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] != '$' || i + 1 >= s.size()) {
      out += s[i];
      continue;
    }
    const char next = s[i + 1];
    if (next == '$') {
      out += '$';
      ++i;
    } else if (is_var_start(next)) {
      std::size_t j = i + 1;
      while (j < s.size() && is_var_char(s[j])) ++j;
      const std::string name(s.substr(i + 1, j - i - 1));
      if (const auto* v = lookup(name)) out += *v; else unset_warning(name);
      i = j - 1;
    } else if (next == '{') {
      const std::size_t close = matching_brace(s, i + 2);
      if (close == std::string_view::npos)
        fail("invalid interpolation format in '" + std::string(s) + "': missing '}'");
      const std::string_view body = s.substr(i + 2, close - i - 2);
      std::size_t j = 0;
      while (j < body.size() && is_var_char(body[j])) ++j;
      const std::string name(body.substr(0, j));
      if (name.empty() || !is_var_start(name[0]))
        fail("invalid interpolation format in '" + std::string(s) + "'");
      const std::string_view rest = body.substr(j);
      const std::string* v = lookup(name);
      if (rest.empty()) {
        if (v != nullptr) out += *v; else unset_warning(name);
      } else {
        const bool colon = rest[0] == ':';
        const std::string_view op_arg = colon ? rest.substr(1) : rest;
        if (op_arg.empty()) fail("invalid interpolation format in '" + std::string(s) + "'");
        const char op = op_arg[0];
        const std::string_view arg = op_arg.substr(1);
        const bool is_set = v != nullptr && (!colon || !v->empty());
        if (op == '-') {
          out += is_set ? *v : interpolate(arg, env, warnings);
        } else if (op == '+') {
          if (is_set) out += interpolate(arg, env, warnings);
        } else if (op == '?') {
          if (!is_set)
            fail("required variable " + name + " is missing a value: " +
                 interpolate(arg, env, warnings));
          out += *v;
        } else {
          fail("invalid interpolation format in '" + std::string(s) + "'");
        }
      }
      i = close;
    } else {
      out += '$';
    }
  }
  return out;
}

std::vector<std::string> split_command(std::string_view s) {
  std::vector<std::string> words;
  std::string cur;
  bool in_word = false;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const char c = s[i];
    if (c == ' ' || c == '\t' || c == '\n' || c == '\r') {
      if (in_word) words.push_back(std::move(cur));
      cur.clear();
      in_word = false;
    } else if (c == '\'') {
      in_word = true;
      const auto end = s.find('\'', i + 1);
      if (end == std::string_view::npos) fail("unterminated single quote in '" + std::string(s) + "'");
      cur.append(s.substr(i + 1, end - i - 1));
      i = end;
    } else if (c == '"') {
      in_word = true;
      std::size_t j = i + 1;
      for (; j < s.size() && s[j] != '"'; ++j) {
        if (s[j] == '\\' && j + 1 < s.size() &&
            (s[j + 1] == '"' || s[j + 1] == '\\' || s[j + 1] == '$' || s[j + 1] == '`')) {
          ++j;
        }
        cur += s[j];
      }
      if (j >= s.size()) fail("unterminated double quote in '" + std::string(s) + "'");
      i = j;
    } else if (c == '\\') {
      in_word = true;
      if (i + 1 < s.size()) cur += s[++i];
    } else {
      in_word = true;
      cur += c;
    }
  }
  if (in_word) words.push_back(std::move(cur));
  return words;
}

std::chrono::milliseconds parse_duration(std::string_view text) {
  const std::string s(text);
  if (s.empty()) fail("empty duration");
  double total_ms = 0;
  std::size_t i = 0;
  bool any = false;
  while (i < s.size()) {
    std::size_t j = i;
    while (j < s.size() && (std::isdigit(static_cast<unsigned char>(s[j])) || s[j] == '.')) ++j;
    if (j == i) fail("bad duration '" + s + "' (expected e.g. 10s, 500ms, 1m30s)");
    const double value = std::stod(s.substr(i, j - i));
    std::size_t k = j;
    while (k < s.size() && std::isalpha(static_cast<unsigned char>(s[k]))) ++k;
    const std::string unit = s.substr(j, k - j);
    double scale = 0;
    if (unit.empty() || unit == "s") scale = 1000;
    else if (unit == "ms") scale = 1;
    else if (unit == "us" || unit == "µs") scale = 1e-3;
    else if (unit == "ns") scale = 1e-6;
    else if (unit == "m") scale = 60e3;
    else if (unit == "h") scale = 3600e3;
    else fail("bad duration unit '" + unit + "' in '" + s + "'");
    if (unit.empty() && (any || k != s.size())) fail("bad duration '" + s + "'");
    total_ms += value * scale;
    any = true;
    i = k;
  }
  return std::chrono::milliseconds(static_cast<long long>(total_ms + 0.5));
}

namespace {
const std::vector<std::pair<std::string, int>>& signal_table() {
  static const std::vector<std::pair<std::string, int>> table = {
      {"HUP", SIGHUP},   {"INT", SIGINT},   {"QUIT", SIGQUIT}, {"KILL", SIGKILL},
      {"USR1", SIGUSR1}, {"USR2", SIGUSR2}, {"TERM", SIGTERM}, {"CONT", SIGCONT},
      {"STOP", SIGSTOP}, {"ABRT", SIGABRT}, {"ALRM", SIGALRM}, {"PWR", SIGPWR},
      {"WINCH", SIGWINCH}};
  return table;
}
}  // namespace

int parse_signal(std::string_view text) {
  std::string s(text);
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
  if (!s.empty() && std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isdigit(c); })) {
    const int n = std::stoi(s);
    if (n > 0 && n < 65) return n;
  }
  if (s.rfind("SIG", 0) == 0) s = s.substr(3);
  for (const auto& [name, sig] : signal_table())
    if (name == s) return sig;
  fail("unknown stop_signal '" + std::string(text) + "'");
}

std::string signal_name(int sig) {
  for (const auto& [name, n] : signal_table())
    if (n == sig) return "SIG" + name;
  return "signal " + std::to_string(sig);
}

Project load_compose_file(const std::filesystem::path& file, const LoadOptions& options) {
  Node root;
  try {
    root = YAML::LoadFile(file.string());
  } catch (const YAML::BadFile&) {
    fail("cannot read compose file '" + file.string() + "'");
  } catch (const YAML::Exception& e) {
    fail("malformed compose file '" + file.string() + "': " + e.what());
  }
  const auto abs = std::filesystem::absolute(file);
  try {
    return load(root, abs, abs.parent_path(), options);
  } catch (const YAML::Exception& e) {
    fail("malformed compose file '" + file.string() + "': " + e.what());
  }
}

Project load_compose_string(const std::string& yaml, const std::filesystem::path& dir,
                            const LoadOptions& options) {
  try {
    return load(YAML::Load(yaml), {}, dir, options);
  } catch (const YAML::Exception& e) {
    fail(std::string("malformed compose file: ") + e.what());
  }
}

namespace {
std::string normalise_name(std::string_view raw) {
  std::string out;
  for (char c : raw) {
    const auto u = static_cast<unsigned char>(c);
    if (std::isalnum(u)) out += static_cast<char>(std::tolower(u));
    else if (c == '_' || c == '-') out += c;
  }
  return out.empty() ? std::string("default") : out;
}
}  // namespace

std::string project_name(const Project& project, std::string_view override_name, const Env& env) {
  if (!override_name.empty()) return normalise_name(override_name);
  if (auto it = env.find("COMPOSE_PROJECT_NAME"); it != env.end() && !it->second.empty())
    return normalise_name(it->second);
  if (!project.name.empty()) return normalise_name(project.name);
  return normalise_name(project.dir.filename().string());
}

std::string peek_project_name(const std::filesystem::path& file, std::string_view override_name,
                              const Env& env) {
  Project p;
  const auto abs = std::filesystem::absolute(file);
  p.dir = abs.parent_path();
  if (override_name.empty()) {
    try {
      const Node root = YAML::LoadFile(file.string());
      if (root.IsMap() && root["name"] && root["name"].IsScalar())
        p.name = interpolate(root["name"].Scalar(), env);
    } catch (const YAML::Exception&) {
      // fall back to the directory name
    }
  }
  return project_name(p, override_name, env);
}

std::string to_yaml(const Project& project) {
  YAML::Emitter e;
  e << YAML::BeginMap;
  if (!project.name.empty()) e << YAML::Key << "name" << YAML::Value << project.name;
  if (!project.exit_with.empty())
    e << YAML::Key << "x-tsmpc-exit-with" << YAML::Value << project.exit_with;
  e << YAML::Key << "services" << YAML::Value << YAML::BeginMap;
  for (const auto& s : project.services) {
    e << YAML::Key << s.name << YAML::Value << YAML::BeginMap;
    if (!s.entrypoint.empty())
      e << YAML::Key << "entrypoint" << YAML::Value << YAML::Flow << s.entrypoint;
    e << YAML::Key << "command" << YAML::Value << YAML::Flow << s.command;
    if (!s.environment.empty()) {
      e << YAML::Key << "environment" << YAML::Value << YAML::BeginMap;
      for (const auto& [k, v] : s.environment) e << YAML::Key << k << YAML::Value << v;
      e << YAML::EndMap;
    }
    if (!s.depends_on.empty()) {
      e << YAML::Key << "depends_on" << YAML::Value << YAML::BeginMap;
      for (const auto& d : s.depends_on) {
        e << YAML::Key << d.service << YAML::Value << YAML::BeginMap << YAML::Key << "condition"
          << YAML::Value
          << (d.condition == DependCondition::Started ? "service_started"
                                                      : "service_completed_successfully")
          << YAML::EndMap;
      }
      e << YAML::EndMap;
    }
    e << YAML::Key << "restart" << YAML::Value << YAML::DoubleQuoted << s.restart_string();
    if (!s.profiles.empty()) e << YAML::Key << "profiles" << YAML::Value << YAML::Flow << s.profiles;
    if (!s.working_dir.empty())
      e << YAML::Key << "working_dir" << YAML::Value << s.working_dir.string();
    if (!s.image.empty()) e << YAML::Key << "image" << YAML::Value << s.image;
    if (!s.network_mode.empty()) e << YAML::Key << "network_mode" << YAML::Value << s.network_mode;
    if (!s.ipc.empty()) e << YAML::Key << "ipc" << YAML::Value << s.ipc;
    if (!s.volumes.empty()) e << YAML::Key << "volumes" << YAML::Value << YAML::Flow << s.volumes;
    e << YAML::Key << "stop_signal" << YAML::Value << s.stop_signal_name;
    e << YAML::Key << "stop_grace_period" << YAML::Value
      << (std::to_string(s.stop_grace_period.count()) + "ms");
    e << YAML::EndMap;
  }
  e << YAML::EndMap << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

}  // namespace tsmpc::launch
