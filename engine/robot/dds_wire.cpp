#include "engine/robot/dds_wire.h"

#include <cmath>

#include "engine/core/error.h"

namespace okrobot::robot::dds {

void check(dds_return_t rc, const char* what) {
  if (rc < 0) throw Error(Code::unavailable, std::string(what) + " failed: " + dds_strretcode(rc));
}

Participant::Participant(int domain) : domain_(domain) {
  if (domain < 0 || domain > 232)
    throw Error(Code::invalid_argument, "DDS domain must be 0..232, got " + std::to_string(domain), "domain");
  handle_ = dds_create_participant(static_cast<dds_domainid_t>(domain), nullptr, nullptr);
  check(handle_, "dds_create_participant (check CYCLONEDDS_URI)");
}

Participant::~Participant() {
  if (handle_ > 0) dds_delete(handle_);
}

namespace {

dds_qos_t* makeQos(const QosSpec& spec) {
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, spec.reliable ? DDS_RELIABILITY_RELIABLE : DDS_RELIABILITY_BEST_EFFORT,
                       DDS_MSECS(100));
  dds_qset_durability(qos, spec.transient_local ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, spec.depth);
  // ROS 2 speaks XCDR1 (classic CDR); say so explicitly so no peer is offered XCDR2.
  const dds_data_representation_id_t xcdr1 = DDS_DATA_REPRESENTATION_XCDR1;
  dds_qset_data_representation(qos, 1, &xcdr1);
  return qos;
}

dds_entity_t makeTopic(const Participant& pp, const dds_topic_descriptor_t& desc, const std::string& name) {
  const dds_entity_t topic = dds_create_topic(pp.handle(), &desc, name.c_str(), nullptr, nullptr);
  check(topic, ("dds_create_topic " + name).c_str());
  return topic;
}

}  // namespace

dds_entity_t createWriter(const Participant& pp, const dds_topic_descriptor_t& desc,
                          const std::string& topic, const QosSpec& spec) {
  const dds_entity_t t = makeTopic(pp, desc, topic);
  dds_qos_t* qos = makeQos(spec);
  const dds_entity_t writer = dds_create_writer(pp.handle(), t, qos, nullptr);
  dds_delete_qos(qos);
  check(writer, ("dds_create_writer " + topic).c_str());
  return writer;
}

dds_entity_t createReader(const Participant& pp, const dds_topic_descriptor_t& desc,
                          const std::string& topic, const QosSpec& spec) {
  const dds_entity_t t = makeTopic(pp, desc, topic);
  dds_qos_t* qos = makeQos(spec);
  const dds_entity_t reader = dds_create_reader(pp.handle(), t, qos, nullptr);
  dds_delete_qos(qos);
  check(reader, ("dds_create_reader " + topic).c_str());
  return reader;
}

std::uint32_t publicationMatches(dds_entity_t writer) {
  dds_publication_matched_status_t st{};
  if (dds_get_publication_matched_status(writer, &st) < 0) return 0;
  return st.current_count;
}

std::uint32_t subscriptionMatches(dds_entity_t reader) {
  dds_subscription_matched_status_t st{};
  if (dds_get_subscription_matched_status(reader, &st) < 0) return 0;
  return st.current_count;
}

void deleteEntity(dds_entity_t entity) {
  if (entity > 0) dds_delete(entity);
}

void toRosTime(double seconds, std::int32_t& sec, std::uint32_t& nanosec) {
  double whole = std::floor(seconds);
  sec = static_cast<std::int32_t>(whole);
  nanosec = static_cast<std::uint32_t>(std::llround((seconds - whole) * 1e9) % 1000000000LL);
}

double wallSeconds() {
  using namespace std::chrono;
  return duration<double>(system_clock::now().time_since_epoch()).count();
}

}  // namespace okrobot::robot::dds
