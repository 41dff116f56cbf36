#!/usr/bin/env python3
"""`make install` into a temporary prefix, then a consumer project uses it.

Run by ctest (tests/CMakeLists.txt, "# --- daemon"):
  slantd_install.py BUILD_DIR CMAKE WORK_DIR [TOOLCHAIN_FILE]
Installs the Development and Daemon components of BUILD_DIR (the library with its
CMake package, slantd, its configuration, the systemd unit) into WORK_DIR/prefix-*,
checks what landed there, runs the installed slantd on the installed configuration,
and builds and runs a tiny project that does find_package(slant) and links slant::core
(with the same toolchain file in a cross build; its programs then run under qemu-user).
Exit 0 = every check held.
"""
import os
import re
import shutil
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from checks import check, exit_code  # noqa: E402


def run(args, **kw):
    print("run:", " ".join(args), flush=True)
    p = subprocess.run(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, **kw)
    if p.returncode != 0:
        print(p.stdout)
    return p


CONSUMER_CMAKE = """cmake_minimum_required(VERSION 3.16)
project(slant_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(slant 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE slant::core slant::config slant::slog slant::mavlink
                      slant::hokuyo slant::onboard slant::scenario slant::sim)
"""

CONSUMER_MAIN = """#include <cstdint>
#include <cstdio>
#include <memory>

#include "slant/config_file.hpp"
#include "slant/hokuyo/encoder.hpp"
#include "slant/mount.hpp"
#include "slant/onboard_chain.hpp"
#include "slant/pipeline.hpp"
#include "slant/sim/scenario.hpp"
#include "slant/sim/simulator.hpp"
#include "slant/slog/writer.hpp"

int main() {
  // Known answer of the mount geometry (cli.md's slant-mount example).
  std::printf("max_height_m = %.2f\\n", slant::max_height_for_kappa(12.0 * slant::kDegToRad, 30.0));
  // The whole method links: an empty scan without navigation gives no height.
  auto pipeline = std::make_unique<slant::Pipeline>();
  slant::NavBuffer nav;
  auto scan = std::make_unique<slant::Scan>();
  const slant::ScanResult& r = pipeline->process(*scan, nav);
  std::printf("height_valid = %d (%s)\\n", r.height.valid() ? 1 : 0, slant::to_string(r.height.status));
  // The layers above: the SCIP encoder, the onboard chain, a recording writer, the simulator.
  char tm[64];
  std::printf("tm1_bytes = %zu\\n", slant::hokuyo::encode_tm1_reply("TM1", 1234, tm, sizeof tm));
  slant::OnboardChain chain(slant::Config{}, [](const slant::ScanResult&, const slant::Scan&, std::int64_t) {});
  std::printf("chain_scans = %llu\\n", static_cast<unsigned long long>(chain.counters().scans_processed));
  slant::slog::Writer writer;
  const slant::sim::Scenario s = slant::sim::parse_scenario(
      "duration_s = 1.0\\n[flight]\\nwaypoints = [[0.0, 0.0, -3.0], [5.0, 0.0, -3.0]]\\n", "c.toml");
  slant::sim::Simulator sim(s);
  auto sim_scan = std::make_unique<slant::sim::SimScan>();
  slant::sim::SimNav sim_nav{};
  slant::sim::Simulator::Event kind{};
  int scans = 0;
  while (sim.next(kind, *sim_scan, sim_nav)) scans += kind == slant::sim::Simulator::Event::kScan;
  std::printf("sim_scans = %d\\n", scans);
  return 0;
}
"""


def main():
    if len(sys.argv) not in (4, 5):
        print(__doc__)
        return 2
    build, cmake, work = sys.argv[1:4]
    toolchain = sys.argv[4] if len(sys.argv) == 5 else ""
    os.makedirs(work, exist_ok=True)
    tmp = tempfile.mkdtemp(dir=work, prefix="install-")
    try:
        prefix = os.path.join(tmp, "prefix")
        for component in ("Development", "Daemon"):
            p = run([cmake, "--install", build, "--prefix", prefix, "--component", component])
            check(p.returncode == 0, f"cmake --install --component {component} into {prefix}")

        installed = set()
        for root, _, files in os.walk(prefix):
            installed.update(os.path.relpath(os.path.join(root, f), prefix) for f in files)
        # The library directory is lib/ or lib/<multiarch>/ (GNUInstallDirs).
        libdir = next((os.path.dirname(f) for f in installed if f.endswith("libslant_core.a")), "lib")
        for rel in ("bin/slantd", "etc/slant/slantd.toml", "lib/systemd/system/slantd.service",
                    f"{libdir}/libslant_core.a", f"{libdir}/cmake/slant/slantConfig.cmake",
                    f"{libdir}/cmake/slant/slantConfigVersion.cmake",
                    f"{libdir}/cmake/slant/slantTargets.cmake",
                    "include/slant/pipeline.hpp", "include/slant/scan.hpp", "include/slant/config_file.hpp",
                    "include/slant/slog/writer.hpp", "include/slant/mavlink/nav_decoder.hpp",
                    "include/slant/hokuyo/driver.hpp", "include/slant/onboard_chain.hpp",
                    "include/slant/sim/simulator.hpp"):
            check(rel in installed, f"installed {rel}")
        for lib in ("config", "slog", "mavlink", "hokuyo", "onboard", "scenario", "sim"):
            check(f"{libdir}/libslant_{lib}.a" in installed, f"installed the library slant::{lib}")

        unit_path = os.path.join(prefix, "lib/systemd/system/slantd.service")
        unit = open(unit_path).read() if os.path.exists(unit_path) else ""
        check(f"ExecStart={prefix}/bin/slantd --config {prefix}/etc/slant/slantd.toml" in unit,
              "the unit starts the installed slantd with the installed configuration")
        check(re.search(r"^Restart=on-failure$", unit, re.M) is not None,
              "the unit restarts the daemon if it dies (Restart=on-failure)")
        check("@" not in unit, "no unexpanded @VARIABLE@ left in the unit")
        check(re.search(r"^WantedBy=multi-user.target$", unit, re.M) is not None,
              "the unit can be enabled (WantedBy=multi-user.target)")

        slantd = os.path.join(prefix, "bin/slantd")
        if os.path.exists(slantd):
            p = run([slantd, "--config", os.path.join(prefix, "etc/slant/slantd.toml"),
                     "--print-config"])
            check(p.returncode == 0, "the installed slantd reads the installed configuration")
            check("serial = '/dev/ttyACM0'" in p.stdout and "fifo_priority = 50" in p.stdout,
                  "the effective configuration is the installed one (serial, fifo_priority)")

        src = os.path.join(tmp, "consumer")
        os.makedirs(src)
        with open(os.path.join(src, "CMakeLists.txt"), "w") as f:
            f.write(CONSUMER_CMAKE)
        with open(os.path.join(src, "main.cpp"), "w") as f:
            f.write(CONSUMER_MAIN)
        out = os.path.join(src, "build")
        gen = ["-G", "Ninja"] if shutil.which("ninja") else []
        cross = [f"-DCMAKE_TOOLCHAIN_FILE={toolchain}"] if toolchain else []
        # The library's own build flags where they bind a consumer (a sanitizer's runtime).
        flags = []
        for var, env in (("CMAKE_CXX_FLAGS", "SLANT_CONSUMER_CXX_FLAGS"),
                         ("CMAKE_EXE_LINKER_FLAGS", "SLANT_CONSUMER_LINKER_FLAGS")):
            if os.environ.get(env, "").strip():
                flags.append(f"-D{var}={os.environ[env]}")
        p = run([cmake, "-S", src, "-B", out, *gen, *cross, *flags, f"-DCMAKE_PREFIX_PATH={prefix}",
                 "-DCMAKE_BUILD_TYPE=Release"])
        check(p.returncode == 0, "a consumer project configures with find_package(slant 0.1)")
        p = run([cmake, "--build", out, "-j2"])
        check(p.returncode == 0, "the consumer builds and links every slant:: library")
        exe = os.path.join(out, "consumer")
        if os.path.exists(exe):
            p = run([exe])
            print(p.stdout)
            check(p.returncode == 0 and "max_height_m = 6.24" in p.stdout,
                  "the consumer computes the mount geometry (6.24 m at kappa 12 deg, 30 m)")
            check("height_valid = 0 (no navigation)" in p.stdout or "height_valid = 0" in p.stdout,
                  "the consumer ran the pipeline (no height without navigation)")
            check("tm1_bytes = 0" not in p.stdout and "chain_scans = 0" in p.stdout,
                  "the consumer used the SCIP encoder and the onboard chain")
            check("sim_scans = 40" in p.stdout, "the consumer simulated 1 s of flight: 40 scans")
        else:
            check(False, "consumer executable built")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return exit_code()


if __name__ == "__main__":
    sys.exit(main())
