// Cyclone DDS, loaded when first used. Linking libddsc made every `okrobot` command, `--help`
// included, map it and its dependencies (iceoryx, OpenSSL) and resolve their symbols at start-up:
// about a third of the process's start-up time. Only `serve` and `sim` talk DDS, so the
// executable does not link libddsc; it defines the few C entry points okrobot calls, and the
// first call dlopen()s the library (once, thread-safe) and forwards to it. Signatures come from
// Cyclone's own header, so a mismatch does not compile. A missing library throws
// Error(Code::unavailable) naming it.
#include <dds/dds.h>
#include <dlfcn.h>

#include <mutex>
#include <string>

#include "engine/core/error.h"

namespace okrobot::robot {
namespace {

void* library() {
  static void* handle = nullptr;
  static std::once_flag once;
  std::call_once(once, [] { handle = ::dlopen(OKROBOT_DDSC_SONAME, RTLD_NOW | RTLD_LOCAL); });
  if (handle == nullptr) {
    const char* why = ::dlerror();
    throw Error(Code::unavailable, std::string("cannot load Cyclone DDS (" OKROBOT_DDSC_SONAME "): ") +
                                       (why != nullptr ? why : "dlopen failed"));
  }
  return handle;
}

// The library's `name`, as a pointer of the type the header declares for it. Each forwarder
// resolves its symbol once (a function-local static).
template <class F>
F symbol(const char* name) {
  void* p = ::dlsym(library(), name);
  if (p == nullptr) throw Error(Code::unavailable, std::string("Cyclone DDS has no symbol ") + name);
  return reinterpret_cast<F>(p);
}

}  // namespace
}  // namespace okrobot::robot

#define OKROBOT_DDS_CALL(name, ...)                                        \
  static const auto fn = okrobot::robot::symbol<decltype(&::name)>(#name); \
  return fn(__VA_ARGS__)

extern "C" {

dds_entity_t dds_create_participant(const dds_domainid_t domain, const dds_qos_t* qos,
                                    const dds_listener_t* listener) {
  OKROBOT_DDS_CALL(dds_create_participant, domain, qos, listener);
}
dds_qos_t* dds_create_qos(void) { OKROBOT_DDS_CALL(dds_create_qos); }
dds_entity_t dds_create_reader(dds_entity_t participant_or_subscriber, dds_entity_t topic,
                               const dds_qos_t* qos, const dds_listener_t* listener) {
  OKROBOT_DDS_CALL(dds_create_reader, participant_or_subscriber, topic, qos, listener);
}
dds_entity_t dds_create_topic(dds_entity_t participant, const dds_topic_descriptor_t* descriptor,
                              const char* name, const dds_qos_t* qos, const dds_listener_t* listener) {
  OKROBOT_DDS_CALL(dds_create_topic, participant, descriptor, name, qos, listener);
}
dds_entity_t dds_create_writer(dds_entity_t participant_or_publisher, dds_entity_t topic,
                               const dds_qos_t* qos, const dds_listener_t* listener) {
  OKROBOT_DDS_CALL(dds_create_writer, participant_or_publisher, topic, qos, listener);
}
dds_return_t dds_delete(dds_entity_t entity) { OKROBOT_DDS_CALL(dds_delete, entity); }
void dds_delete_qos(dds_qos_t* __restrict qos) { OKROBOT_DDS_CALL(dds_delete_qos, qos); }
dds_return_t dds_get_instance_handle(dds_entity_t entity, dds_instance_handle_t* ihdl) {
  OKROBOT_DDS_CALL(dds_get_instance_handle, entity, ihdl);
}
dds_return_t dds_get_publication_matched_status(dds_entity_t writer,
                                                dds_publication_matched_status_t* status) {
  OKROBOT_DDS_CALL(dds_get_publication_matched_status, writer, status);
}
dds_return_t dds_get_subscription_matched_status(dds_entity_t reader,
                                                 dds_subscription_matched_status_t* status) {
  OKROBOT_DDS_CALL(dds_get_subscription_matched_status, reader, status);
}
void dds_qset_data_representation(dds_qos_t* __restrict qos, uint32_t n,
                                  const dds_data_representation_id_t* values) {
  OKROBOT_DDS_CALL(dds_qset_data_representation, qos, n, values);
}
void dds_qset_durability(dds_qos_t* __restrict qos, dds_durability_kind_t kind) {
  OKROBOT_DDS_CALL(dds_qset_durability, qos, kind);
}
void dds_qset_history(dds_qos_t* __restrict qos, dds_history_kind_t kind, int32_t depth) {
  OKROBOT_DDS_CALL(dds_qset_history, qos, kind, depth);
}
void dds_qset_reliability(dds_qos_t* __restrict qos, dds_reliability_kind_t kind,
                          dds_duration_t max_blocking_time) {
  OKROBOT_DDS_CALL(dds_qset_reliability, qos, kind, max_blocking_time);
}
dds_return_t dds_return_loan(dds_entity_t entity, void** buf, int32_t bufsz) {
  OKROBOT_DDS_CALL(dds_return_loan, entity, buf, bufsz);
}
const char* dds_strretcode(dds_return_t ret) { OKROBOT_DDS_CALL(dds_strretcode, ret); }
dds_return_t dds_take(dds_entity_t reader_or_condition, void** buf, dds_sample_info_t* si, size_t bufsz,
                      uint32_t maxs) {
  OKROBOT_DDS_CALL(dds_take, reader_or_condition, buf, si, bufsz, maxs);
}
dds_return_t dds_write(dds_entity_t writer, const void* data) { OKROBOT_DDS_CALL(dds_write, writer, data); }

}  // extern "C"
