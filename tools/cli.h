// The `soffit` command line: one subcommand per job.
//
// Every subcommand is registered by a function in tools/commands.h. A subcommand reports
// failure by throwing soffit::StatusError (or returning a non-zero code); RunCli turns any
// error into one line on stderr, "soffit: <message>", and exit code 2 for bad input, 1 for
// internal or system failures. Nothing else reaches the terminal on failure.
//
// Two executables run it (the `soffit` launcher picks one, tools/launcher.cpp): soffit-cli
// with every subcommand, and soffit-blend with `blend` alone, which links only the libraries
// that blend needs.
#pragma once

#include <initializer_list>

namespace CLI {
class App;
}

namespace soffit {

using AddCommandFn = void (*)(CLI::App& app, int* exit_code);

// Sets glibc's malloc options (before any thread allocates: call it first in main), registers
// `commands` and runs the one argv names. Returns the process's exit code.
int RunCli(int argc, char** argv, const char* version, std::initializer_list<AddCommandFn> commands);

}  // namespace soffit
