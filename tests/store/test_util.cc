#include "tests/store/test_util.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

extern char** environ;

namespace hs::testing_util {

TempDir::TempDir() {
  std::string tmpl = ::testing::TempDir() + "hs_test_XXXXXX";
  char* made = mkdtemp(tmpl.data());
  if (made == nullptr) ADD_FAILURE() << "mkdtemp failed for " << tmpl;
  path_ = tmpl;
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

namespace {
std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int Spawn(const std::vector<std::string>& argv, const std::string& out, const std::string& err) {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&actions, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) {
    ADD_FAILURE() << "posix_spawn " << argv[0] << " failed: " << rc;
    return -1;
  }
  return pid;
}
}  // namespace

ProcessResult RunProcess(const std::vector<std::string>& argv) {
  TempDir io;
  const std::string out = io.Sub("out"), err = io.Sub("err");
  ProcessResult r;
  const int pid = Spawn(argv, out, err);
  if (pid < 0) return r;
  int status = 0;
  waitpid(pid, &status, 0);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
  r.out = Slurp(out);
  r.err = Slurp(err);
  return r;
}

int StartProcess(const std::vector<std::string>& argv) { return Spawn(argv, "/dev/null", "/dev/null"); }

std::string StageKeyFromChildOutput(const std::string& out) {
  const size_t a = out.find("key=");
  if (a == std::string::npos) return "";
  const size_t b = out.find(' ', a);
  return out.substr(a + 4, b - a - 4);
}

}  // namespace hs::testing_util
