#pragma once
// Running the built `cannula` binary (CANNULA_CLI) from tests: a fixture with a private temp
// directory, stdout and stderr captured separately, and JSON parsing of the output.

#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

namespace cannula::test {

struct CliResult {
  int code = -1;
  std::string out, err;
};

/// Single-quotes a shell argument.
inline std::string shellQuote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

inline std::string readWholeFile(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = std::filesystem::temp_directory_path() /
           (std::string("cannula_test_") + info->test_suite_name() + "_" +
            std::to_string(::getpid()) + "_" + info->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }

  /// Runs the CLI with the given arguments; stdout and stderr are captured separately.
  CliResult run(const std::vector<std::string>& args) const {
    std::string command = shellQuote(CANNULA_CLI);
    for (const std::string& a : args) command += " " + shellQuote(a);
    const std::filesystem::path out = dir_ / "stdout.txt", err = dir_ / "stderr.txt";
    command += " >" + shellQuote(out.string()) + " 2>" + shellQuote(err.string());
    const int status = std::system(command.c_str());
    CliResult r;
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = readWholeFile(out);
    r.err = readWholeFile(err);
    return r;
  }

  /// Runs with --json appended, expects `code` and returns the parsed stdout.
  nlohmann::json runJson(std::vector<std::string> args, int code = 0) const {
    args.push_back("--json");
    const CliResult r = run(args);
    EXPECT_EQ(r.code, code) << "stderr: " << r.err << "\nstdout: " << r.out;
    try {
      return nlohmann::json::parse(r.out);
    } catch (const std::exception& e) {
      ADD_FAILURE() << "stdout is not JSON (" << e.what() << "): " << r.out
                    << "\nstderr: " << r.err;
      return nlohmann::json::object();
    }
  }

  /// Writes `text` to a file of the temp directory and returns its path.
  std::filesystem::path write(const std::string& name, const std::string& text) const {
    const std::filesystem::path p = dir_ / name;
    std::ofstream(p, std::ios::binary) << text;
    return p;
  }

  /// Starts the CLI with `args` in the background (stdout and stderr to out_ and err_, files of
  /// the temp directory) and returns its pid (<= 0 when it could not be started): for tests
  /// that signal a running command.
  pid_t start(const std::vector<std::string>& args) {
    out_ = dir_ / "stdout.txt";
    err_ = dir_ / "stderr.txt";
    std::vector<std::string> argv_text = {CANNULA_CLI};
    argv_text.insert(argv_text.end(), args.begin(), args.end());
    const pid_t pid = ::fork();
    if (pid == 0) {
      const int o = ::open(out_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      const int e = ::open(err_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (o < 0 || e < 0 || ::dup2(o, 1) < 0 || ::dup2(e, 2) < 0) ::_exit(127);
      std::vector<char*> argv;
      for (std::string& s : argv_text) argv.push_back(s.data());
      argv.push_back(nullptr);
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
    return pid;
  }

  std::filesystem::path dir_;
  std::filesystem::path out_, err_;  ///< start()'s stdout and stderr files
};

}  // namespace cannula::test
