#include "engine/core/error.h"

namespace okrobot {

namespace {

using Table = std::array<CodeInfo, kCodeCount>;

constexpr Table kTable = {{
#define OKROBOT_ERROR_ROW(name, status, title) CodeInfo{Code::name, #name, status, title},
    OKROBOT_ERROR_CODES(OKROBOT_ERROR_ROW)
#undef OKROBOT_ERROR_ROW
}};

// The table is indexed by the enum's value: check at compile time that the rows are in order.
constexpr bool rowsInOrder() {
  for (std::size_t i = 0; i < kTable.size(); ++i)
    if (static_cast<std::size_t>(kTable[i].code) != i) return false;
  return true;
}
static_assert(rowsInOrder(), "code table rows must follow the enum order");

const CodeInfo& row(Code code) {
  const auto i = static_cast<std::size_t>(code);
  // An out-of-range value can only come from a bad cast; report it as internal.
  return i < kTable.size() ? kTable[i] : kTable[static_cast<std::size_t>(Code::internal)];
}

}  // namespace

const Table& codeTable() { return kTable; }

std::string_view codeName(Code code) { return row(code).name; }

int httpStatusFor(Code code) { return row(code).http_status; }

std::string_view titleFor(Code code) { return row(code).title; }

}  // namespace okrobot
