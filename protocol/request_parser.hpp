#pragma once
// Private to protocol/: the server's HTTP request parser. Beast's own
// http::request_parser (Boost 1.74) has three gaps a hostile client can use:
//  - a header or trailer field over 65,533 bytes makes basic_fields throw
//    std::length_error inside the read handler, which ends the process;
//  - the chunked trailer is held to no limit (header_limit covers the header only);
//  - a Transfer-Encoding that is not exactly "chunked" ("xchunked", "gzip")
//    is read as no body at all, so the body is taken for the next request.
// This parser fills the same request message but checks each field first,
// counts the trailer against the header limit and drops it (the API reads
// nothing from a trailer, and no trailer field may pose as a header), and
// refuses any other transfer coding. It never throws.
//
// The bytes it has not parsed yet sit in the session's buffer: bound that
// buffer too (request_buffer_limit) so that a trailer that never ends cannot
// grow it.

#include <cstddef>
#include <cstdint>
#include <string>

#include <boost/beast/http.hpp>

namespace lamina::protocol::detail {

/// What the parser refused beyond Beast's own errors (those come as Beast's
/// error codes; these as http::error::header_limit or bad_transfer_encoding,
/// with this saying which).
enum class ParseRefusal {
  none,
  field_too_large,         ///< one header field over k_max_field_bytes
  trailer_too_large,       ///< the chunked trailer over the header limit
  bad_transfer_encoding,   ///< a Transfer-Encoding other than "chunked"
};

/// Beast stores a field's name and value lengths in 16 bits.
inline constexpr std::size_t k_max_field_bytes = 65'533;

/// The largest buffer a session may need for one request's unparsed bytes:
/// a whole header (or trailer), plus one read's worth of what follows it.
inline std::size_t request_buffer_limit(std::size_t max_header_bytes) { return max_header_bytes + 16 * 1024; }

class RequestParser final : public boost::beast::http::basic_parser<true> {
 public:
  using message_type = boost::beast::http::request<boost::beast::http::string_body>;
  using error_code = boost::beast::error_code;
  using string_view = boost::beast::string_view;

  RequestParser(std::uint32_t max_header_bytes, std::uint64_t max_body_bytes);

  message_type& get() { return message_; }
  const message_type& get() const { return message_; }
  message_type release() { return std::move(message_); }

  ParseRefusal refusal() const { return refusal_; }
  /// Bytes of trailer fields seen so far (name, ": ", value and CRLF each).
  std::size_t trailer_bytes() const { return trailer_bytes_; }

 private:
  void on_request_impl(boost::beast::http::verb method, string_view method_string, string_view target, int version,
                       error_code& ec) override;
  void on_response_impl(int status, string_view reason, int version, error_code& ec) override;
  void on_field_impl(boost::beast::http::field name, string_view name_string, string_view value,
                     error_code& ec) override;
  void on_header_impl(error_code& ec) override;
  void on_body_init_impl(const boost::optional<std::uint64_t>& content_length, error_code& ec) override;
  std::size_t on_body_impl(string_view body, error_code& ec) override;
  void on_chunk_header_impl(std::uint64_t size, string_view extensions, error_code& ec) override;
  std::size_t on_chunk_body_impl(std::uint64_t remain, string_view body, error_code& ec) override;
  void on_finish_impl(error_code& ec) override;

  void refuse(ParseRefusal why, boost::beast::http::error code, error_code& ec);

  message_type message_;
  const std::uint32_t max_header_bytes_;
  std::size_t trailer_bytes_ = 0;
  ParseRefusal refusal_ = ParseRefusal::none;
};

}  // namespace lamina::protocol::detail
