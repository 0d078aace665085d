// `dtx markers edit` as a process (docs/markers.md, "The editor"): the exit
// codes of bad inputs, the printed URL, the API's answers against
// schemas/markers-edit.schema.json, Done over HTTP (exit 0) and SIGTERM
// (exit 8), never a partial output. The page itself: tests/js/markers_editor.mjs.

#include <csignal>
#include <cstdio>
#include <regex>

#include "common/cli_test.h"

#include <httplib.h>  // after Eigen: its <resolv.h> defines a `_res` macro

namespace {

const std::string kSumner = kData + "/sumner/";

// dtx markers edit running in the background: its pid and the URL it printed.
struct EditProcess {
  std::FILE* pipe = nullptr;
  int pid = -1;
  int port = 0;
  std::string token, lines;
  explicit EditProcess(const std::string& args) {
    pipe = ::popen(("echo $$; exec " + dtx_exe() + " markers edit " + args + " 2>&1").c_str(), "r");
    REQUIRE(pipe);
    char line[4096];
    REQUIRE(std::fgets(line, sizeof line, pipe));
    pid = std::stoi(line);
    const std::regex url(R"(open http://127\.0\.0\.1:(\d+)/\?token=([0-9a-f]{32}))");
    while (port == 0 && std::fgets(line, sizeof line, pipe)) {
      lines += line;
      std::smatch m;
      const std::string s = line;
      if (std::regex_search(s, m, url)) {
        port = std::stoi(m[1]);
        token = m[2];
      }
    }
    INFO(lines);
    REQUIRE(port > 0);
  }
  // Waits for the exit; the exit code, the rest of the output in `lines`.
  int finish() {
    char line[4096];
    while (std::fgets(line, sizeof line, pipe)) lines += line;
    const int status = ::pclose(pipe);
    pipe = nullptr;
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  }
  ~EditProcess() {
    if (pipe) {
      ::kill(pid, SIGKILL);
      ::pclose(pipe);
    }
  }
};

}  // namespace

TEST_CASE("markers edit: bad inputs exit like the other markers commands", "[cli][editor]") {
  const fs::path dir = dtx::test::fresh_dir("edit-cli-bad");
  const std::string out = (dir / "m.json").string();
  const std::string horse = quote(kSumner + "horse-reference.obj"), camel = quote(kSumner + "camel-reference.obj");

  auto r = run(dtx_exe() + " markers edit " + quote((dir / "missing.obj").string()) + " " + camel + " -o " + quote(out));
  CHECK(r.code == 3);
  CHECK_THAT(r.err, Contains("missing.obj"));
  r = run(dtx_exe() + " markers edit " + horse + " " + camel + " -o " + quote((dir / "m.cons").string()));
  CHECK(r.code == 2);
  CHECK_THAT(r.err, Contains("as .json"));
  r = run(dtx_exe() + " markers edit " + horse + " " + camel);
  CHECK(r.code == 2);
  r = run(dtx_exe() + " markers edit " + horse + " " + camel + " --port 0 -o " + quote(out));
  CHECK(r.code == 2);
  // an output that is an input is refused before anything is served
  r = run(dtx_exe() + " markers edit " + horse + " " + camel + " --markers " + quote(kSumner + "horse-camel.cons") +
          " -o " + quote(kSumner + "horse-camel.cons"));
  CHECK(r.code == 2);
  // markers that do not fit the meshes
  const std::string bad = (dir / "bad.cons").string();
  dtx::write_file_atomic(bad, "3\n0, 0\n1, 1\n99999, 2\n");
  r = run(dtx_exe() + " markers edit " + horse + " " + camel + " --markers " + quote(bad) + " -o " + quote(out));
  CHECK(r.code == 5);
  CHECK_THAT(r.err, Contains("bad.cons") && Contains("99999"));
  CHECK(!fs::exists(out));
}

TEST_CASE("markers edit: Done from the page exits 0, SIGTERM exits 8, nothing half-written", "[cli][editor]") {
  const fs::path dir = dtx::test::fresh_dir("edit-cli-run");
  const std::string out = (dir / "m.json").string();
  const std::string args = quote(kSumner + "horse-reference.obj") + " " + quote(kSumner + "camel-reference.obj") +
                           " --markers " + quote(kSumner + "horse-camel.cons") + " -o " + quote(out);
  {
    EditProcess p(args);
    httplib::Client c("127.0.0.1", p.port);
    c.set_read_timeout(120, 0);
    const httplib::Headers auth{{"X-Dtx-Token", p.token}};
    CHECK(c.Get("/api/session")->status == 403);
    std::vector<std::string> answers;  // each JSON answer, for the schema check below
    auto keep = [&](const httplib::Result& r) {
      REQUIRE(r);
      answers.push_back((dir / ("answer-" + std::to_string(answers.size()) + ".json")).string());
      dtx::write_file_atomic(answers.back(), r->body);
      return json::parse(r->body);
    };
    const auto session = keep(c.Get("/api/session", auth));
    REQUIRE(session["markers"].size() == 107);
    json pairs = {{"pairs", session["markers"]}};
    const auto fit = keep(c.Post("/api/fit", auth, pairs.dump(), "application/json"));
    CHECK(fit["fit"]["mean_distance"].get<double>() < 0.005);
    json two = {{"pairs", json::array({session["markers"][0], session["markers"][1]})}};
    CHECK(keep(c.Post("/api/fit", auth, two.dump(), "application/json"))["ok"] == false);
    CHECK(keep(c.Post("/api/save", auth, pairs.dump(), "application/json"))["ok"] == true);
    CHECK(keep(c.Post("/api/done", auth, "", "application/json"))["ok"] == true);
    answers.push_back((dir / "request.json").string());
    dtx::write_file_atomic(answers.back(), pairs.dump());
    for (const std::string& a : answers) {
      const auto v = run("python3 " + quote(kSrc + "/tests/schema_check.py") + " " +
                         quote(kSrc + "/schemas/markers-edit.schema.json") + " " + quote(a));
      INFO(a << ": " << v.out << v.err);
      CHECK(v.code == 0);
    }
    INFO(p.lines);
    CHECK(p.finish() == 0);
    CHECK_THAT(p.lines, Contains("markers saved to"));
    // what was saved checks out against the meshes like the file it came from
    const auto check = run(dtx_exe() + " markers check " + quote(kSumner + "horse-reference.obj") + " " +
                           quote(kSumner + "camel-reference.obj") + " --markers " + quote(out) + " --no-fit --strict");
    CHECK(check.code == 0);
    CHECK_THAT(check.out, Contains(": 107 (107 distinct)"));
  }
  fs::remove(out);
  {
    EditProcess p(args);
    ::kill(p.pid, SIGTERM);
    CHECK(p.finish() == 8);
    CHECK_THAT(p.lines, Contains("interrupted") && Contains("nothing saved"));
    CHECK(!fs::exists(out));
  }
}
