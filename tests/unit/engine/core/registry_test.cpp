#include "engine/core/registry.h"

#include <gtest/gtest.h>

#include "engine/core/error.h"

namespace okrobot {
namespace {

struct Shape {
  virtual ~Shape() = default;
  virtual double area() const = 0;
};
struct Square : Shape {
  explicit Square(double s) : side(s) {}
  double area() const override { return side * side; }
  double side;
};
struct Circle : Shape {
  explicit Circle(double r) : radius(r) {}
  double area() const override { return 3.0 * radius * radius; }
  double radius;
};

using ShapeRegistry = Registry<Shape, double>;

ShapeRegistry shapes() {
  ShapeRegistry r("geometry.shape");
  r.add({"square", "four equal sides", {"geometry.size"}, [](double s) { return std::make_unique<Square>(s); }});
  r.add({"circle", "round", {"geometry.size"}, [](double s) { return std::make_unique<Circle>(s); }});
  return r;
}

TEST(Registry, CreatesByNameAndListsNamesInRegistrationOrder) {
  const ShapeRegistry r = shapes();
  EXPECT_DOUBLE_EQ(r.create("square", 2.0)->area(), 4.0);
  EXPECT_DOUBLE_EQ(r.create("circle", 1.0)->area(), 3.0);
  EXPECT_EQ(r.names(), (std::vector<std::string>{"square", "circle"}));
  EXPECT_EQ(r.choice().config_key, "geometry.shape");
  EXPECT_EQ(r.at("square").summary, "four equal sides");
}

TEST(Registry, UnknownNameIsAConfigErrorListingValidNames) {
  const ShapeRegistry r = shapes();
  try {
    r.create("triangle", 1.0);
    FAIL() << "expected invalid_config";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::invalid_config);
    EXPECT_EQ(e.field(), "geometry.shape");
    EXPECT_NE(std::string(e.what()).find("'triangle' is not one of: square, circle"), std::string::npos) << e.what();
  }
}

TEST(Registry, BadRegistrationsAreBugs) {
  ShapeRegistry r = shapes();
  EXPECT_THROW(r.add({"square", "", {}, [](double s) { return std::make_unique<Square>(s); }}), Error);
  EXPECT_THROW(r.add({"", "", {}, [](double s) { return std::make_unique<Square>(s); }}), Error);
  EXPECT_THROW(r.add({"hexagon", "", {}, nullptr}), Error);
  EXPECT_EQ(r.names().size(), 2u);
}

}  // namespace
}  // namespace okrobot
