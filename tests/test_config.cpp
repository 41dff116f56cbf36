#include <catch2/catch.hpp>

#include <cstdio>
#include <cstdlib>
#include <string>
#include <unistd.h>

#include "slant/config_file.hpp"

using namespace slant;

namespace {
std::string error_of(const std::string& text) {
  Config c;
  try {
    apply_config(text, "test.toml", c);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST_CASE("defaults are the paper's thresholds") {
  const Config c;
  CHECK(c.pipeline.ground.lift_m == 0.1);
  CHECK(c.pipeline.boxes.growing_m == 0.1);
  CHECK(c.pipeline.boxes.combining_m == 0.1);
  CHECK(c.pipeline.gate.distance_m == 6.0);
  CHECK(c.pipeline.gate.tolerance == 0.1);
  CHECK(c.pipeline.gate.min_hits == 20);
  CHECK(c.pipeline.ground.min_scans == 20);
  CHECK(c.pipeline.ground.min_travel_m == 2.0);
  CHECK(c.realtime.rate_hz == 40.0);
}

TEST_CASE("a file sets what it names and keeps the rest") {
  Config c;
  apply_config(R"(
[mount]
kappa_deg = 6.0
lever_arm_m = [0.1, 0.0, 0.2]
self_hit_steps = [[0, 30], [1050, 1080]]
[gate]
min_hits = 12
[links]
nav_sources = [[1, 1], [2, 0]]
)", "test.toml", c);
  CHECK(c.pipeline.mount.kappa_rad * kRadToDeg == Approx(6.0));
  CHECK(c.pipeline.mount.lever_arm_body.z() == Approx(0.2));
  CHECK(c.pipeline.self_hit.n_intervals == 2);
  CHECK(c.pipeline.self_hit.step_intervals[1][0] == 1050);
  CHECK(c.pipeline.gate.min_hits == 12);
  CHECK(c.pipeline.gate.distance_m == 6.0);
  REQUIRE(c.links.nav_sources.size() == 2);
  CHECK(c.links.nav_sources[1].compid == 0);
}

TEST_CASE("unknown keys and tables are errors naming the key and the line") {
  CHECK(error_of("[gate]\nmin_hit = 3\n") == "test.toml:2: key 'gate.min_hit': unknown key");
  CHECK(error_of("[gates]\nmin_hits = 3\n").find("key 'gates': unknown key") != std::string::npos);
  CHECK(error_of("[mount]\nkappa_deg = \"twelve\"\n") == "test.toml:2: key 'mount.kappa_deg': expected a number");
  CHECK(error_of("[mount]\nkappa_deg = 95.0\n").find("must be within") != std::string::npos);
  CHECK(error_of("[height]\nwindow = 0\n").find("key 'height.window'") != std::string::npos);
  CHECK(error_of("[scanner]\ntimestamp_at = \"middle\"\n").find("\"step0\" or \"rear\"") != std::string::npos);
  CHECK(error_of("[links]\nsigning_key = \"abc\"\n").find("64 hex") != std::string::npos);
  CHECK(error_of("[mount\nkappa_deg = 1\n").rfind("test.toml:1:", 0) == 0);  // TOML syntax error: file:line:col
}

TEST_CASE("the printed configuration reads back to the same values") {
  Config c;
  apply_config("[mount]\nkappa_deg = 7.5\nupside_down = true\n[scanner]\nserial = \"/dev/ttyACM0\"\n"
               "[pipeline]\ndeskew = true\n[links]\nnav_source_address = \"192.168.1.20\"\n", "a.toml", c);
  Config back;
  apply_config(to_toml(c), "printed", back);
  CHECK(back.pipeline.mount.kappa_rad == Approx(c.pipeline.mount.kappa_rad));
  CHECK(back.pipeline.mount.upside_down);
  CHECK(back.scanner.serial_device == "/dev/ttyACM0");
  CHECK(back.pipeline.deskew);
  CHECK(back.links.nav_source_address == "192.168.1.20");
  CHECK(to_toml(back) == to_toml(c));
}

TEST_CASE("[mount] mirror: read, checked with one message, printed back, and taken from a recording") {
  Config c;
  apply_config("[mount]\nmirror_steps = [1060, 1080]\nmirror_range_m = 0.045\nmirror_tilt_deg = [1.5, -0.5]\n",
               "m.toml", c);
  const Mirror& m = c.pipeline.mount.mirror;
  CHECK(m.present());
  CHECK(m.first_step == 1060);
  CHECK(m.last_step == 1080);
  CHECK(m.range_m == Approx(0.045));
  CHECK(m.tilt_forward_rad * kRadToDeg == Approx(1.5));
  CHECK(m.tilt_right_rad * kRadToDeg == Approx(-0.5));
  Config back;
  apply_config(to_toml(c), "printed", back);
  CHECK(back.pipeline.mount.mirror == m);
  CHECK_FALSE(Config{}.pipeline.mount.mirror.present());
  CHECK(to_toml(Config{}).find("mirror") == std::string::npos);
  CHECK(error_of("[mount]\nmirror_steps = [10, 5]\n") ==
        "test.toml:2: key 'mount.mirror_steps': expected [first, last] integers with 0 <= first <= last <= 1080");
  CHECK(error_of("[mount]\nmirror_tilt_deg = [50.0, 0.0]\n").find("within [-45, 45] deg") != std::string::npos);
  CHECK(error_of("[mount]\nmirror_tilt_deg = [1.0]\n").find("expected an array of 2 numbers") != std::string::npos);
  Mount from_meta;
  apply_recording_meta("[mount]\nkappa_deg = 12.0\nmirror_steps = [0, 19]\nmirror_range_m = 0.05\n", "f.slog", from_meta);
  CHECK(from_meta.mirror.last_step == 19);
}

TEST_CASE("recording meta sets the mount and ignores keys it does not know") {
  Mount m;
  apply_recording_meta("[sensor]\nmodel = \"UTM-30LX\"\n[mount]\nkappa_deg = 6.0\nlever_arm_m = [0.0, 0.0, 0.1]\n"
                       "upside_down = false\nfuture_key = 3\n[software]\nversion = \"x\"\n", "f.slog", m);
  CHECK(m.kappa_rad * kRadToDeg == Approx(6.0));
  CHECK(m.lever_arm_body.z() == Approx(0.1));
}

TEST_CASE("a recording's configuration: its meta mount, a file over it that wins only where it sets one") {
  char dir[] = "/tmp/slant-config-XXXXXX";
  REQUIRE(mkdtemp(dir) != nullptr);
  const auto write = [&](const char* name, const char* text) {
    const std::string path = std::string(dir) + "/" + name;
    std::FILE* f = std::fopen(path.c_str(), "w");
    REQUIRE(f != nullptr);
    std::fputs(text, f);
    std::fclose(f);
    return path;
  };
  const std::string meta = "[mount]\nkappa_deg = 6.0\n";
  Config c;
  CHECK_FALSE(load_config_for_recording(meta, "f.slog", "", c));
  CHECK(c.pipeline.mount.kappa_rad * kRadToDeg == Approx(6.0));
  const std::string no_mount = write("no-mount.toml", "[height]\nmethod = \"paper\"\n");
  CHECK_FALSE(load_config_for_recording(meta, "f.slog", no_mount, c));
  CHECK(c.pipeline.mount.kappa_rad * kRadToDeg == Approx(6.0));  // from the recording
  CHECK(c.pipeline.height_method == HeightMethod::kPaper);       // from the file
  const std::string mount = write("mount.toml", "[mount]\nkappa_deg = 14.0\n");
  CHECK(load_config_for_recording(meta, "f.slog", mount, c));
  CHECK(c.pipeline.mount.kappa_rad * kRadToDeg == Approx(14.0));
  std::remove(no_mount.c_str());
  std::remove(mount.c_str());
  rmdir(dir);
}

TEST_CASE("the [prefilter] table sets the scan pre-filter and prints back") {
  Config c;
  CHECK(c.pipeline.prefilter.enabled);
  apply_config("[prefilter]\nenabled = false\nveil_max_angle_deg = 12.5\nspurious_min_jump_m = 0.4\n"
               "spurious_min_jump_rel = 0.2\nconfirm_window_steps = 5\nconfirm_range_m = 0.2\n"
               "confirm_range_rel = 0.05\nhistory_scans = 3\n", "p.toml", c);
  const slant::ScanFilterConfig& f = c.pipeline.prefilter;
  CHECK_FALSE(f.enabled);
  CHECK(f.veil_max_angle_deg == 12.5);
  CHECK(f.spurious_min_jump_m == 0.4);
  CHECK(f.spurious_min_jump_rel == 0.2);
  CHECK(f.confirm_window_steps == 5);
  CHECK(f.confirm_range_m == 0.2);
  CHECK(f.confirm_range_rel == 0.05);
  CHECK(f.history_scans == 3);
  Config back;
  apply_config(to_toml(c), "printed", back);
  CHECK_FALSE(back.pipeline.prefilter.enabled);
  CHECK(back.pipeline.prefilter.history_scans == 3);
  CHECK(back.pipeline.prefilter.veil_max_angle_deg == 12.5);
  Config bad;
  CHECK_THROWS_WITH(apply_config("[prefilter]\nhistory_scans = 9\n", "p.toml", bad), Catch::Contains("history_scans"));
  CHECK_THROWS_WITH(apply_config("[prefilter]\nveil = 3\n", "p.toml", bad), Catch::Contains("unknown key"));
}

TEST_CASE("[pipeline] nav_time_offset_ms: read, range checked with one message, printed back") {
  Config c;
  CHECK(c.pipeline.nav_time_offset_ms == 0.0);
  apply_config("[pipeline]\nnav_time_offset_ms = 19.5\n", "n.toml", c);
  CHECK(c.pipeline.nav_time_offset_ms == 19.5);
  Config back;
  apply_config(to_toml(c), "printed", back);
  CHECK(back.pipeline.nav_time_offset_ms == 19.5);
  apply_config("[pipeline]\nnav_time_offset_ms = -4\n", "n.toml", c);  // an integer is a number
  CHECK(c.pipeline.nav_time_offset_ms == -4.0);
  CHECK(error_of("[pipeline]\nnav_time_offset_ms = 250.0\n") ==
        "test.toml:2: key 'pipeline.nav_time_offset_ms': must be within [-100, 100]");
  CHECK(error_of("[pipeline]\nnav_time_offset_ms = \"20ms\"\n") ==
        "test.toml:2: key 'pipeline.nav_time_offset_ms': expected a number");
}
