// seamhead command line: parses arguments and dispatches to the commands in
// cli_scan.cpp (scan, replay) and cli_calibration.cpp (calibration tools).
#include <cstdio>
#include <string>

#include "tools/cli/cli.h"

namespace seamhead::cli {

int Usage(const char* why) {
  std::fprintf(stderr, "seamhead: %s\n%s", why, kUsage);
  return 2;
}

int Fail(const Status& s) {
  std::fprintf(stderr, "seamhead: error: %s\n", s.message());
  return 1;
}

}  // namespace seamhead::cli

using namespace seamhead::cli;

int main(int argc, char** argv) {
  if (argc < 2) return Usage("no command");
  Options o;
  o.command = argv[1];
  if (o.command == "--help" || o.command == "-h" || o.command == "help") {
    std::fputs(kUsage, stdout);
    return 0;
  }
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {  // `seamhead scan --help` as well as `seamhead --help`
      std::fputs(kUsage, stdout);
      return 0;
    }
    auto value = [&](std::string* dst) {
      if (i + 1 >= argc) return false;
      *dst = argv[++i];
      return true;
    };
    bool ok = true;
    if (a == "--sim")
      ok = value(&o.scene);
    else if (a == "--out")
      ok = value(&o.out);
    else if (a == "--rig")
      ok = value(&o.rig);
    else if (a == "--config")
      ok = value(&o.config);
    else if (a == "--calib")
      ok = value(&o.calib);
    else if (a == "--save-capture")
      ok = value(&o.save_capture);
    else if (a == "--pairs")
      ok = value(&o.pairs);
    else if (a == "--list")
      ok = value(&o.list);
    else if (a == "--board")
      ok = value(&o.board);
    else if (a == "--square")
      ok = value(&o.square);
    else if (a == "--truth")
      ok = value(&o.truth);
    else if (a == "--poses")
      ok = value(&o.poses);
    else if (a == "--points")
      ok = value(&o.points);
    else if (a == "--flange")
      ok = value(&o.flange);
    else if (!a.empty() && a[0] != '-' && o.capture.empty())
      o.capture = a;
    else
      return Usage(("unknown argument '" + a + "'").c_str());
    if (!ok) return Usage(("'" + a + "' needs a value").c_str());
  }
  if (o.command == "scan") {
    if (o.scene.empty()) return Usage("scan needs --sim <scene.yaml>");
    if (o.out.empty()) return Usage("scan needs --out <dir>");
    return RunScan(o);
  }
  if (o.command == "replay") {
    if (o.capture.empty()) return Usage("replay needs a capture directory");
    if (o.out.empty()) return Usage("replay needs --out <dir>");
    return RunReplay(o);
  }
  if (o.command == "handeye") {
    if (o.poses.empty() || o.calib.empty() || o.out.empty())
      return Usage("handeye needs --poses, --calib and --out");
    return RunHandEye(o);
  }
  if (o.command == "sim-handeye") {
    if (o.calib.empty() || o.out.empty()) return Usage("sim-handeye needs --calib and --out");
    return RunSimHandEye(o);
  }
  if (o.command == "register") {
    if (o.points.empty() || o.calib.empty() || o.out.empty())
      return Usage("register needs --points, --calib and --out");
    return RunRegister(o);
  }
  if (o.command == "sim-chain") {
    if (o.calib.empty() || o.out.empty()) return Usage("sim-chain needs --calib and --out");
    return RunSimChain(o);
  }
  if (o.command == "sim-calib") {
    if (o.out.empty()) return Usage("sim-calib needs --out <dir>");
    return RunSimCalib(o);
  }
  if (o.command == "calibrate") {
    if (o.pairs.empty() == o.list.empty())
      return Usage("calibrate needs one of --pairs <dir> or --list <file>");
    if (o.board.empty()) return Usage("calibrate needs --board <cols>x<rows>");
    if (o.out.empty()) return Usage("calibrate needs --out <calib.yaml>");
    return RunCalibrate(o);
  }
  return Usage(("unknown command '" + o.command + "'").c_str());
}
