// Runs the built `soffit` binary from a test and captures what a user would see.
#pragma once

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

namespace soffit::testing {

struct CliResult {
  int exit_code = -1;
  std::string out;  // stdout
  std::string err;  // stderr
};

// `args` is passed through the shell; quote paths that need it.
inline CliResult RunSoffit(const std::string& args) {
  const std::string err_file = ::testing::TempDir() + "soffit_cli_stderr_" +
                               std::to_string(::getpid()) + ".txt";
  const std::string command = std::string(SOFFIT_CLI) + " " + args + " 2>" + err_file;
  CliResult r;
  FILE* pipe = ::popen(command.c_str(), "r");
  if (pipe == nullptr) return r;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), pipe)) > 0) r.out.append(buf.data(), n);
  const int status = ::pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  if (FILE* f = std::fopen(err_file.c_str(), "r")) {
    while ((n = std::fread(buf.data(), 1, buf.size(), f)) > 0) r.err.append(buf.data(), n);
    std::fclose(f);
    std::remove(err_file.c_str());
  }
  return r;
}

// A path quoted for the shell RunSoffit passes `args` through.
inline std::string Quoted(const std::filesystem::path& p) { return "'" + p.string() + "'"; }

// A whole file's bytes ("" when it cannot be read), for byte-identity checks.
inline std::string FileBytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

}  // namespace soffit::testing
