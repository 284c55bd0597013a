#include "mcap/export.hpp"

#include <algorithm>
#include <type_traits>

#include "mcap/cdr.hpp"
#include "mcap/idl_text.hpp"
#include "mcap/run_samples.hpp"

namespace tsmpc::mcap {

namespace {

template <class T>
std::string type_name() {
  return typename dds::TypeTraits<T>::PubSubType().getName();
}

struct Channels {
  Writer& w;
  std::map<std::string, std::uint16_t> ids;      // topic -> channel
  std::map<std::uint16_t, std::uint32_t> seq;    // channel -> last sequence
  std::map<std::string, std::uint16_t> schemas;  // type name -> schema

  template <class T>
  void add(const char* topic) {
    const auto name = type_name<T>();
    auto s = schemas.find(name);
    if (s == schemas.end()) s = schemas.emplace(name, w.add_schema(name, "omgidl", idl_text())).first;
    ids[topic] = w.add_channel(s->second, topic, "cdr");
  }
  template <class T>
  void write(const char* topic, std::int64_t log_ns, std::int64_t publish_ns, const T& m) {
    const auto ch = ids.at(topic);
    w.write(ch, ++seq[ch], static_cast<std::uint64_t>(log_ns), static_cast<std::uint64_t>(publish_ns), to_cdr(m));
  }
};

}  // namespace

ExportStats export_mcap(const recording::RunReader& reader, const std::vector<std::string>& run_ids,
                        const std::filesystem::path& out, const WriterOptions& options) {
  std::vector<std::string> ids = run_ids;
  if (ids.empty())
    for (const auto& r : reader.runs()) ids.push_back(r.run_id);
  // Every run is read (and refused, naming it) before the output is created.
  std::vector<RunSamples> runs;
  for (const auto& id : ids) {
    try {
      runs.push_back(run_samples(reader, id));
    } catch (const std::exception& e) {
      throw InputError(e.what());
    }
  }

  ExportStats st;
  Writer w(out, options);
  Channels ch{w, {}, {}, {}};
  ch.add<msg::RunInfo>(dds::topic::run_info);
  ch.add<msg::ControllerConfig>(dds::topic::controller_config);
  ch.add<msg::PlantState>(dds::topic::plant_state);
  ch.add<msg::Membership>(dds::topic::membership);
  ch.add<msg::LocalControl>(dds::topic::local_control);
  ch.add<msg::Command>(dds::topic::command);
  ch.add<msg::RunEvent>(dds::topic::run_event);
  ch.add<msg::RunEvent>(dds::topic::run_diagnostic);

  // The runs' messages in one log-time order (runs of one database may overlap in time).
  struct Ref {
    std::int64_t log_ns;
    std::size_t run;
    std::ptrdiff_t index;  // -1: the run's RunInfo
  };
  std::vector<Ref> order;
  for (std::size_t r = 0; r < runs.size(); ++r) {
    order.push_back({runs[r].info_ns, r, -1});
    for (std::size_t i = 0; i < runs[r].samples.size(); ++i)
      order.push_back({runs[r].samples[i].log_ns, r, static_cast<std::ptrdiff_t>(i)});
    st.left_out.insert(st.left_out.end(), runs[r].left_out.begin(), runs[r].left_out.end());
    st.recorded_times += runs[r].recorded;
  }
  std::stable_sort(order.begin(), order.end(), [](const Ref& a, const Ref& b) { return a.log_ns < b.log_ns; });
  for (const auto& ref : order) {
    const auto& run = runs[ref.run];
    if (ref.index < 0) {
      ch.write(dds::topic::run_info, run.info_ns, run.info_ns, run.info);
      ++st.messages[dds::topic::run_info];
      continue;
    }
    const auto& s = run.samples[static_cast<std::size_t>(ref.index)];
    std::visit([&](const auto& m) { ch.write(s.topic, s.log_ns, s.publish_ns, m); }, s.sample);
    ++st.messages[s.topic];
  }
  st.runs = runs.size();
  st.file = w.finish();
  return st;
}

}  // namespace tsmpc::mcap
