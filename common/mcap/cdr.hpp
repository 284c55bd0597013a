#pragma once
// A tsmpc message as DDS carries it: the generated PubSubType's serialization (XCDR1, little
// endian), the 4-byte encapsulation header included; what an MCAP `cdr` message or a Foxglove
// `cdr` channel carries.
#include <cstddef>
#include <stdexcept>
#include <string>
#include <vector>

#include <fastdds/rtps/common/SerializedPayload.h>

#include <tsmpc/dds/topics.hpp>

namespace tsmpc::mcap {

template <class T>
std::vector<std::byte> to_cdr(const T& message) {
  typename dds::TypeTraits<T>::PubSubType type;
  T& m = const_cast<T&>(message);  // the generated serializer takes a non-const pointer and only reads
  eprosima::fastrtps::rtps::SerializedPayload_t payload(type.getSerializedSizeProvider(&m)());
  if (!type.serialize(&m, &payload)) throw std::runtime_error(std::string("cannot serialize ") + type.getName());
  const auto* p = reinterpret_cast<const std::byte*>(payload.data);
  return {p, p + payload.length};
}

}  // namespace tsmpc::mcap
