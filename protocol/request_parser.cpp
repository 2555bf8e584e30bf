#include "protocol/request_parser.hpp"

namespace lamina::protocol::detail {

namespace http = boost::beast::http;

namespace {

RequestParser::string_view trimmed(RequestParser::string_view text) {
  while (!text.empty() && (text.front() == ' ' || text.front() == '\t')) text.remove_prefix(1);
  while (!text.empty() && (text.back() == ' ' || text.back() == '\t')) text.remove_suffix(1);
  return text;
}

}  // namespace

RequestParser::RequestParser(std::uint32_t max_header_bytes, std::uint64_t max_body_bytes)
    : max_header_bytes_(max_header_bytes) {
  header_limit(max_header_bytes);
  body_limit(max_body_bytes);
}

void RequestParser::refuse(ParseRefusal why, http::error code, error_code& ec) {
  refusal_ = why;
  ec = code;
}

void RequestParser::on_request_impl(http::verb method, string_view method_string, string_view target, int version,
                                    error_code& ec) {
  try {
    message_.target(target);
    if (method != http::verb::unknown)
      message_.method(method);
    else
      message_.method_string(method_string);
    message_.version(version);
  } catch (const std::exception&) {
    ec = http::error::bad_target;
  }
}

void RequestParser::on_response_impl(int, string_view, int, error_code& ec) {
  ec = http::error::bad_version;  // never called for a request parser
}

void RequestParser::on_field_impl(http::field name, string_view name_string, string_view value, error_code& ec) {
  if (name_string.size() > k_max_field_bytes || value.size() > k_max_field_bytes)
    return refuse(is_header_done() ? ParseRefusal::trailer_too_large : ParseRefusal::field_too_large,
                  http::error::header_limit, ec);
  if (is_header_done()) {
    // A trailer field: counted against the header limit, then dropped.
    trailer_bytes_ += name_string.size() + value.size() + 4;
    if (trailer_bytes_ > max_header_bytes_) refuse(ParseRefusal::trailer_too_large, http::error::header_limit, ec);
    return;
  }
  if (name == http::field::transfer_encoding && !boost::beast::iequals(trimmed(value), "chunked"))
    return refuse(ParseRefusal::bad_transfer_encoding, http::error::bad_transfer_encoding, ec);
  try {
    message_.insert(name, name_string, value);
  } catch (const std::exception&) {  // std::length_error, std::bad_alloc
    refuse(ParseRefusal::field_too_large, http::error::header_limit, ec);
  }
}

void RequestParser::on_header_impl(error_code& ec) { ec = {}; }

void RequestParser::on_body_init_impl(const boost::optional<std::uint64_t>& content_length, error_code& ec) {
  ec = {};
  // Beast has already refused a Content-Length over the body limit.
  if (content_length) {
    try {
      message_.body().reserve(static_cast<std::size_t>(*content_length));
    } catch (const std::exception&) {
      ec = http::error::body_limit;
    }
  }
}

std::size_t RequestParser::on_body_impl(string_view body, error_code& ec) {
  try {
    message_.body().append(body.data(), body.size());
  } catch (const std::exception&) {
    ec = http::error::body_limit;
    return 0;
  }
  return body.size();
}

void RequestParser::on_chunk_header_impl(std::uint64_t, string_view, error_code& ec) { ec = {}; }

std::size_t RequestParser::on_chunk_body_impl(std::uint64_t, string_view body, error_code& ec) {
  return on_body_impl(body, ec);
}

void RequestParser::on_finish_impl(error_code& ec) { ec = {}; }

}  // namespace lamina::protocol::detail
