#pragma once
// A child process whose first stdout lines the caller reads (a device's pty path) and whose
// stderr goes to a file (its JSON summary): RigProcess in the tests and serial_bench's simavr
// case start fulcrum_simavr_rig this way.
#include <fcntl.h>
#include <spawn.h>
#include <unistd.h>

#include <string>
#include <vector>

extern char** environ;

namespace fulcrum::test {

// Starts args[0] (a path) with args; its stdout on a pipe, its stderr truncated into
// stderr_path. Returns the pipe's read end (the caller closes it) and sets pid; -1 when the pipe
// or the spawn failed (pid is then -1).
inline int spawn_with_stdout_pipe(std::vector<std::string> args, const std::string& stderr_path, pid_t& pid) {
    pid = -1;
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    int out[2];
    if (::pipe(out) != 0) return -1;
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, out[1], 1);
    posix_spawn_file_actions_addclose(&fa, out[0]);
    posix_spawn_file_actions_addclose(&fa, out[1]);
    posix_spawn_file_actions_addopen(&fa, 2, stderr_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int r = posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    ::close(out[1]);
    if (r != 0) {
        pid = -1;
        ::close(out[0]);
        return -1;
    }
    return out[0];
}

}  // namespace fulcrum::test
