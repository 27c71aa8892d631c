#pragma once
// fulcrum virtual-device --plant furuta [--x0 ARM,PENDULUM,ARM_DOT,PENDULUM_DOT | --x0-deg ...]
//                        [--zero-counts ARM,PENDULUM] [--fault SPEC]... [--seed N]
//                        [--duration S] [--stats-file FILE]
// The Arduino pendulum's firmware on a pseudo-terminal (drivers/virtual/virtual_device.hpp):
// prints the device's path (/dev/pts/N) as the first line of stdout, flushed, then runs until
// SIGINT, SIGTERM or --duration seconds, then prints its statistics as one JSON line on stdout
// (and into --stats-file). x0 in rad and rad/s (--x0-deg: deg and deg/s), emulated time in s.
// Exit 0 after a run; 2 for a bad option ({"error", "field": the option, "kind"}); 1 when the
// pty could not be made.
namespace fulcrum::cli {
int virtual_device_command(int argc, char** argv);
}
