// The `soffit` command line: one executable, one subcommand per job.
//
// Every subcommand is registered by a function in tools/commands.h. A subcommand reports
// failure by throwing soffit::StatusError (or returning a non-zero code); RunCli turns any
// error into one line on stderr, "soffit: <message>", and exit code 2 for bad input, 1 for
// internal or system failures. Nothing else reaches the terminal on failure.
#pragma once

namespace soffit {

int RunCli(int argc, char** argv, const char* version);

}  // namespace soffit
