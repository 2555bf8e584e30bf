// The event stream: a WebSocket that receives every event the hub publishes.
//
//   publisher thread                     session strand
//   deliver(e) ─ lock ─ queue.push(e) ─► post(pump) ─► async_write(e) ─► pump ...
//                 └─ queue full: mark dropped, post(drop) ─► close the socket
//
// deliver() never waits on the network; a client that reads slower than the
// scan publishes fills its bounded queue and is dropped. It may reconnect
// with ?since=N to catch up from the hub's history.

#include <deque>

#include "protocol/server_internal.hpp"

namespace lamina::protocol::detail {

namespace {

class WebSocketSession : public Session, public EventSubscriber, public std::enable_shared_from_this<WebSocketSession> {
 public:
  WebSocketSession(beast::tcp_stream stream, std::shared_ptr<ServerContext> context)
      : ws_(std::move(stream)), context_(std::move(context)) {}

  ~WebSocketSession() override { context_->sessions->remove(this); }

  void run(http::request<http::string_body> request, std::optional<std::uint64_t> since) {
    since_ = since;
    websocket::stream_base::timeout timeout = websocket::stream_base::timeout::suggested(beast::role_type::server);
    timeout.idle_timeout = context_->options.ws_idle_timeout;
    timeout.keep_alive_pings = true;
    ws_.set_option(timeout);
    // A browser offers "lamina.events.v1" (beside its token): the handshake
    // must name the one accepted, or the browser drops the connection.
    const bool offered_v1 = request[http::field::sec_websocket_protocol].find("lamina.events.v1") != beast::string_view::npos;
    ws_.set_option(websocket::stream_base::decorator([offered_v1](websocket::response_type& response) {
      response.set(http::field::server, "laminad");
      if (offered_v1) response.set(http::field::sec_websocket_protocol, "lamina.events.v1");
    }));
    ws_.read_message_max(context_->options.ws_max_incoming_bytes);
    ws_.async_accept(request, beast::bind_front_handler(&WebSocketSession::on_accept, shared_from_this()));
  }

  void close() override {
    net::post(ws_.get_executor(), [self = shared_from_this()] { self->hard_close(); });
  }

  void deliver(std::shared_ptr<const std::string> event) override {
    std::lock_guard lock(mutex_);
    if (closed_) return;
    if (queue_.size() >= context_->options.ws_queue_events) {
      closed_ = true;
      queue_.clear();
      net::post(ws_.get_executor(), [self = shared_from_this()] {
        self->context_->logger->warn("dropping a slow event client: {} events queued",
                                     self->context_->options.ws_queue_events);
        self->hard_close();
      });
      return;
    }
    queue_.push_back(std::move(event));
    if (!pump_scheduled_) {
      pump_scheduled_ = true;
      net::post(ws_.get_executor(), [self = shared_from_this()] { self->pump(); });
    }
  }

 private:
  void on_accept(beast::error_code ec) {
    if (ec) {
      context_->logger->debug("event client handshake failed: {}", ec.message());
      return;
    }
    ws_.text(true);
    context_->hub->subscribe(shared_from_this(), since_, context_->options.ws_queue_events);
    context_->logger->debug("event client connected (since {})", since_ ? std::to_string(*since_) : "-");
    read();
  }

  /// Keeps a read pending so pings, pongs and the close handshake are handled.
  void read() {
    ws_.async_read(read_buffer_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) {
        self->mark_closed();
        return;
      }
      self->read_buffer_.consume(self->read_buffer_.size());  // clients have nothing to say
      self->read();
    });
  }

  void pump() {
    if (writing_) return;  // on_write pumps again
    {
      std::lock_guard lock(mutex_);
      if (closed_ || queue_.empty()) {
        pump_scheduled_ = false;
        return;
      }
      current_ = std::move(queue_.front());
      queue_.pop_front();
    }
    writing_ = true;
    ws_.async_write(net::buffer(*current_), [self = shared_from_this()](beast::error_code ec, std::size_t) {
      self->writing_ = false;
      self->current_.reset();
      if (ec) {
        self->mark_closed();
        return;
      }
      self->pump();
    });
  }

  void mark_closed() {
    std::lock_guard lock(mutex_);
    closed_ = true;
    queue_.clear();
  }

  void hard_close() {
    mark_closed();
    beast::get_lowest_layer(ws_).close();
  }

  websocket::stream<beast::tcp_stream> ws_;
  std::shared_ptr<ServerContext> context_;
  beast::flat_buffer read_buffer_;
  std::optional<std::uint64_t> since_;
  std::shared_ptr<const std::string> current_;  ///< being written (strand only)
  bool writing_ = false;                        ///< strand only

  std::mutex mutex_;  ///< guards the fields below, shared with the publisher
  std::deque<std::shared_ptr<const std::string>> queue_;
  bool pump_scheduled_ = false;
  bool closed_ = false;
};

}  // namespace

void start_websocket_session(beast::tcp_stream stream, http::request<http::string_body> request,
                             std::optional<std::uint64_t> since, std::shared_ptr<ServerContext> context,
                             Session* http_session) {
  auto session = std::make_shared<WebSocketSession>(std::move(stream), context);
  context->sessions->replace(http_session, session);
  session->run(std::move(request), since);
}

}  // namespace lamina::protocol::detail
