// App: report.html as a person sees it: opened in headless Chromium (Debian's `chromium`), with
// its own script run, no console error, the steps and the provoked degraded ranges drawn.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include "../support/scratch.hpp"

namespace {

namespace fs = std::filesystem;

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int sh(const std::string& command) {
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128;
}

const char* kChromium = "chromium --headless --no-sandbox --disable-gpu --enable-logging=stderr --v=0";

// A 20-scan simulated drive is too sparse to track: the run degrades, and its report says so at
// the top, shades the ranges report.json names in every plot and draws every step.
TEST(ReportHtml, ADegradedRunShowsItsStatusAndRangesInABrowser) {
  if (sh("command -v chromium > /dev/null 2>&1") != 0)
    GTEST_SKIP() << "no chromium here (apt-get install chromium): report.html is not opened in a browser";
  const fs::path dir = barymap::test::scratchDir() / "barymap_report_html";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string exe = BARYMAP_EXE;
  ASSERT_EQ(sh(exe + " simulate " + (dir / "seq").string() + " --scans 20 --quiet > /dev/null 2>&1"), 0);
  ASSERT_EQ(sh(exe + " map " + (dir / "seq" / "scans").string() + " -o " + (dir / "map").string() +
               " --quiet > /dev/null 2>&1"),
            3);  // degraded
  const fs::path html = dir / "map" / "report.html";
  ASSERT_TRUE(fs::exists(html));
  const std::string page = slurp(html);
  EXPECT_EQ(page.find("http://"), std::string::npos) << "the report must not fetch anything";
  EXPECT_EQ(page.find("https://"), std::string::npos) << "the report must not fetch anything";

  const int opened = sh(std::string("timeout 120 ") + kChromium + " --dump-dom file://" + html.string() + " > " +
                        (dir / "dom.html").string() + " 2> " + (dir / "console.txt").string());
  ASSERT_EQ(opened, 0) << slurp(dir / "console.txt");
  const std::string dom = slurp(dir / "dom.html"), console = slurp(dir / "console.txt");
  EXPECT_EQ(console.find("CONSOLE"), std::string::npos) << console;  // no script error or message
  EXPECT_NE(dom.find("<h2>Status: degraded</h2>"), std::string::npos);
  // The degraded ranges report.json gives, each shaded in the plots.
  const std::string report = slurp(dir / "map" / "report.json");
  const std::smatch listed = [&] {
    std::smatch m;
    std::regex_search(report, m, std::regex("\"degraded_scan_ranges\": \\[([^\\]]*)\\]"));
    return m;
  }();
  ASSERT_FALSE(listed.empty()) << report;
  int ranges = 0;
  const std::string list = listed[1];
  const std::regex quoted("\"([0-9-]+)\"");
  for (std::sregex_iterator it(list.begin(), list.end(), quoted), end; it != end; ++it) {
    ++ranges;
    EXPECT_NE(dom.find("class=\"degraded\" data-range=\"" + (*it)[1].str() + "\""), std::string::npos)
        << (*it)[1].str();
  }
  EXPECT_GE(ranges, 1);
  // The page's own check, run by the browser: every scan drawn, every range shaded, six curves.
  EXPECT_NE(dom.find("scans drawn 20 of 20, shaded ranges " + std::to_string(ranges) + ", curves 6"), std::string::npos)
      << dom.substr(0, 600);

  const fs::path shot = dir / "report.png";
  ASSERT_EQ(sh(std::string("timeout 120 ") + kChromium + " --screenshot=" + shot.string() +
               " --window-size=1000,2600 file://" + html.string() + " > /dev/null 2>&1"),
            0);
  EXPECT_GT(fs::file_size(shot), 10000u);
}

}  // namespace
