// Shared pieces of the seamhead command line: options, usage, error exit.
#pragma once

#include <string>

#include "algo/core/status.h"

#ifndef SEAMHEAD_CONFIG_DIR
#define SEAMHEAD_CONFIG_DIR "config"
#endif

namespace seamhead::cli {

inline constexpr const char* kUsage =
    "usage:\n"
    "  seamhead scan --sim <scene.yaml> --out <dir> [--rig <rig.yaml>] [--config <scan.yaml>]\n"
    "                [--calib <calib.yaml>] [--save-capture <dir>]\n"
    "  seamhead replay <capture-dir> --out <dir> [--config <scan.yaml>]\n"
    "  seamhead calibrate (--pairs <dir> | --list <file>) --board <cols>x<rows> --square <mm> --out "
    "<calib.yaml>\n"
    "                     [--truth <calib.yaml>]   (compare with a known calibration)\n"
    "  seamhead sim-calib --out <dir> [--rig <rig.yaml>] [--poses 20] [--board 9x6 --square 30]\n"
    "  seamhead register --points <file.csv> --calib <calib.yaml> --out <calib.yaml>\n"
    "  seamhead sim-chain --calib <calib.yaml> --out <dir> [--rig <rig.yaml>]\n"
    "  seamhead handeye --poses <stations.yaml> --calib <calib.yaml> --out <calib.yaml>\n"
    "  seamhead sim-handeye --calib <calib.yaml> --out <dir> [--rig <rig.yaml>]\n"
    "  scan options for a head on the robot: --flange x,y,z,qw,qx,qy,qz (flange pose in the robot base, mm)\n"
    "defaults: --rig " SEAMHEAD_CONFIG_DIR "/rig.yaml, --config " SEAMHEAD_CONFIG_DIR "/scan.yaml\n";

struct Options {
  std::string command, scene, out, rig = SEAMHEAD_CONFIG_DIR "/rig.yaml",
                                   config = SEAMHEAD_CONFIG_DIR "/scan.yaml", calib, save_capture, capture,
                                   pairs, list, board, square, truth, poses, points, flange;
};

// Prints "seamhead: <why>" and the usage; returns exit code 2.
int Usage(const char* why);
// Prints "seamhead: error: <message>" (one line); returns exit code 1.
int Fail(const Status& s);

// Commands (cli_scan.cpp, cli_calibration.cpp).
int RunScan(const Options& o);
int RunReplay(const Options& o);
int RunCalibrate(const Options& o);
int RunSimCalib(const Options& o);
int RunRegister(const Options& o);
int RunSimChain(const Options& o);
int RunHandEye(const Options& o);
int RunSimHandEye(const Options& o);

}  // namespace seamhead::cli
