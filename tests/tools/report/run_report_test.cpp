// The run report: report.json carries the figures, report.html is self-contained (no script,
// no external resource) with the plots inline.
#include "tools/report/run_report.h"

#include <unistd.h>

#include <filesystem>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "io/atomic_file.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;

struct Data {
  Survey survey;
  Alignment alignment;
};

Data MakeData() {
  Data d;
  Camera c;
  c.id = "c0";
  c.width = 100;
  c.height = 80;
  d.survey.cameras.push_back(c);
  d.alignment.canvas.width = 400;
  d.alignment.canvas.height = 100;
  d.alignment.canvas.gsd_m = 0.0005;
  for (int i = 0; i < 4; ++i) {
    SurveyImage im;
    im.path = "images/" + std::to_string(i) + ".jpg";
    im.strip = i / 2;
    im.order = i % 2;
    d.survey.images.push_back(im);
    AlignedImage ai;
    ai.index = i;
    ai.path = im.path;
    ai.strip = im.strip;
    ai.order = im.order;
    ai.placed = i != 3;
    if (!ai.placed) ai.reason = "no usable match with any other image";
    ai.canvas_from_image(0, 2) = 80.0 * i;
    d.alignment.images.push_back(ai);
  }
  for (int i = 0; i + 1 < 3; ++i) {
    PairResidual p;
    p.a = i;
    p.b = i + 1;
    p.kind = i == 1 ? PairKind::kCross : PairKind::kAlong;
    p.matches = 100;
    p.used = true;
    p.rms_px = 0.1 * (i + 1);
    d.alignment.pairs.push_back(p);
  }
  d.alignment.loop_closures = 1;
  d.alignment.solver.push_back({"global", 1, 3, 400, 7, 10, 0.1, 0.25, "converged"});
  return d;
}

TEST(RunReportTest, JsonHoldsTheFigures) {
  const Data d = MakeData();
  RunReport r;
  r.title = "test survey";
  r.survey = &d.survey;
  r.alignment = &d.alignment;
  r.stages.push_back({"align", 1.5, 200 << 20, false, "3 of 4 images placed"});
  r.outputs.push_back({"viewer", "viewer/index.html"});
  const nlohmann::json j = ReportJson(r);
  EXPECT_EQ(j["format"], "soffit-report");
  EXPECT_EQ(j["images"]["placed"], 3);
  ASSERT_EQ(j["images"]["left_out"].size(), 1u);
  EXPECT_EQ(j["images"]["left_out"][0]["reason"], "no usable match with any other image");
  EXPECT_EQ(j["pairs"]["along"]["used"], 1);
  EXPECT_EQ(j["pairs"]["cross"]["used"], 1);
  EXPECT_EQ(j["loop_closures"], 1);
  EXPECT_DOUBLE_EQ(j["pair_rms_px"]["max"].get<double>(), 0.2);
  EXPECT_EQ(j["stages"][0]["name"], "align");
  EXPECT_EQ(j["outputs"]["viewer"], "viewer/index.html");
  EXPECT_TRUE(j["cracks"].is_null());
}

TEST(RunReportTest, HtmlIsSelfContained) {
  const Data d = MakeData();
  RunReport r;
  r.title = "Span <3>";
  r.survey = &d.survey;
  r.alignment = &d.alignment;
  r.cracks = {{"cracks_per_m2", 1.25},
              {"density_legend", {{"colours", {"#440154", "#21918c", "#fde725"}},
                                  {"min", "0"}, {"max", "4 per m2"}}}};
  const std::string html = ReportHtml(r);
  EXPECT_THAT(html, HasSubstr("<h1>Span &lt;3&gt;</h1>"));
  EXPECT_THAT(html, HasSubstr("<svg"));
  EXPECT_THAT(html, HasSubstr("<polygon"));  // the footprint map
  EXPECT_THAT(html, HasSubstr("no usable match"));
  EXPECT_THAT(html, HasSubstr("linearGradient"));  // the density legend
  EXPECT_THAT(html, Not(HasSubstr("<script")));
  EXPECT_THAT(html, Not(HasSubstr("http://")));
  EXPECT_THAT(html, Not(HasSubstr("https://")));

  const fs::path dir = fs::path(::testing::TempDir()) / ("soffit_report_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  ASSERT_TRUE(WriteReport(r, dir).ok());
  EXPECT_TRUE(nlohmann::json::parse(ReadSmallFile(dir / "report.json").value()).is_object());
  EXPECT_TRUE(fs::exists(dir / "report.html"));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace soffit
