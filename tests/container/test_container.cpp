// deploy/compose.yaml run twice with tsmpc-launch, lockstep, the default scenario: natively, and
// with --engine podman (each of the eight services in a container of its own, from the image of
// this build's programs that the `container_image` fixture made). Each run has its own DDS domain
// (domain_for) and run database; the two recordings must be the same to the last bit. Every wait
// is for a launcher's exit; the launcher's --rm and rm -f by name leave no container, the
// fixture's cleanup removes what a killed test left, and the domains' shm files are removed.
#include <gtest/gtest.h>

#include <fstream>
#include <string>
#include <vector>

#include "recording/run_db.hpp"
#include "recording_checks.hpp"
#include "system_test.hpp"

namespace {

using tsmpc::test::check_complete;
using tsmpc::test::expect_same_recording;
using tsmpc::test::kSrc;

constexpr const char* kPodmanProject = "tsmpc-ct-podman";  // fixture.sh cleanup removes its containers

class Container : public tsmpc::test::SystemTest {
 protected:
  Container() : SystemTest({.dir_prefix = "tsmpc-container"}) {}

  void SetUp() override {
    SystemTest::SetUp();
    podman_domain_ = tsmpc::test::domain_for(name_ + ".podman");
    std::ifstream f(TSMPC_IMAGE_NAME_FILE);
    std::getline(f, image_);
  }
  void after_processes() override { tsmpc::test::clean_shm(podman_domain_); }

  // `tsmpc-launch up` of the source tree's deploy/compose.yaml from the source root (the file's
  // relative paths resolve there natively, and in the image's /opt/tsmpc); its exit code.
  int up(const std::string& name, std::vector<std::string> extra, const Env& env) {
    std::vector<std::string> argv{TSMPC_LAUNCH_EXE, "up", "-f", kSrc + "/deploy/compose.yaml",
                                  "--bin-dir", tsmpc::test::kBin, "-p", name};
    argv.insert(argv.end(), extra.begin(), extra.end());
    auto rc = spawn(name, argv, env, kSrc).wait(std::chrono::seconds(180));
    EXPECT_TRUE(rc.has_value()) << name << " did not end";
    return rc.value_or(-1);
  }

  int podman_domain_ = -1;
  std::string image_;
};

TEST_F(Container, PodmanContainersRecordTheNativeRunBitForBit) {
  ASSERT_FALSE(image_.empty()) << "no image name in " << TSMPC_IMAGE_NAME_FILE;
  ASSERT_NE(podman_domain_, domain_);
  const std::string native_db = dir_ + "/native.db";
  ASSERT_EQ(up("tsmpc-ct-native", {},
               {{"TSMPC_DOMAIN", std::to_string(domain_)}, {"TSMPC_MODE", "lockstep"}, {"TSMPC_DB", native_db}}),
            0);

  // In the recorder's container runs/ is the host's TSMPC_RUNS (compose.yaml's volume).
  const std::string runs = dir_ + "/podman-runs";
  ASSERT_EQ(up(kPodmanProject, {"--engine", "podman", "--image", image_},
               {{"TSMPC_DOMAIN", std::to_string(podman_domain_)}, {"TSMPC_MODE", "lockstep"},
                {"TSMPC_RUNS", runs}, {"TSMPC_DB", "runs/podman.db"}}),
            0);
  const std::string log = tsmpc::test::read_file(dir_ + "/" + kPodmanProject + ".log");
  for (const char* s : {"recorder", "estimator", "mpc-oa1", "mpc-oa2", "mpc-oa3", "mpc-oa4", "blender", "plant"})
    EXPECT_NE(log.find(std::string(s) + ": started"), std::string::npos) << s << " was not started\n" << log;
  EXPECT_NE(log.find("engine podman: each service in a container of its own (image " + image_ + ")"),
            std::string::npos)
      << log;

  const tsmpc::recording::RunReader native(native_db), podman(runs + "/podman.db");
  const std::string run_native = only_run(native), run_podman = only_run(podman);
  check_complete(native, run_native, 100);
  check_complete(podman, run_podman, 100);
  expect_same_recording(native, run_native, podman, run_podman);
}

}  // namespace
