//! The service's Rerun gRPC endpoint (`--rerun-grpc-port`): one Rerun message proxy that
//! every job streams its recording into (recording id = job id) and that viewers connect to
//! with `rerun --connect rerun+http://HOST:PORT/proxy`.
//!
//! rerun 0.36.3's own entry points (`serve_grpc`, `re_grpc_server::serve`) bind an address
//! they are given but never report the port they got, and default to 0.0.0.0. Here the
//! listener is bound by us, on exactly the address given (port 0: any free port, reported by
//! [`RerunGrpc::local_addr`]), and Rerun's `MessageProxy` service is served on it with the
//! same layers Rerun's server uses: gRPC-web (for web viewers) and its CORS policy
//! (localhost, 127.0.0.1 and rerun.io origins).

use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr};

use anyhow::Context as _;
use re_protos::sdk_comms::v1alpha1::message_proxy_service_server::MessageProxyServiceServer;
use rerun::external::re_grpc_server::{self, MemoryLimit, MessageProxy, ServerOptions};

/// The URL a viewer (or a `GrpcSink`) connects to for the proxy at `addr`.
pub fn proxy_url(addr: SocketAddr) -> String {
    format!("rerun+http://{addr}/proxy")
}

/// The bound, not yet serving, gRPC endpoint.
pub struct RerunGrpc {
    listener: tokio::net::TcpListener,
    addr: SocketAddr,
    memory_limit: MemoryLimit,
}

impl RerunGrpc {
    /// Binds `addr` exactly (port 0: any free port). Needs a tokio runtime.
    pub async fn bind(addr: SocketAddr, memory_limit_bytes: u64) -> anyhow::Result<RerunGrpc> {
        let listener = tokio::net::TcpListener::bind(addr)
            .await
            .with_context(|| format!("--rerun-grpc-port: cannot bind {addr}"))?;
        let addr = listener.local_addr()?;
        Ok(RerunGrpc {
            listener,
            addr,
            memory_limit: MemoryLimit::from_bytes(memory_limit_bytes),
        })
    }

    /// The address bound (with the real port).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The address this process's jobs stream to: the bound one, or loopback when the
    /// listener is on every interface (0.0.0.0 or ::).
    pub fn client_addr(&self) -> SocketAddr {
        let ip = match self.addr.ip() {
            IpAddr::V4(ip) if ip.is_unspecified() => IpAddr::V4(Ipv4Addr::LOCALHOST),
            IpAddr::V6(ip) if ip.is_unspecified() => IpAddr::V6(Ipv6Addr::LOCALHOST),
            ip => ip,
        };
        SocketAddr::new(ip, self.addr.port())
    }

    /// Serves until `stop` resolves. The proxy keeps every recording's messages for viewers
    /// that connect late, up to the memory limit (then the oldest non-static data goes
    /// first, as in Rerun's own server).
    pub async fn serve(self, stop: impl Future<Output = ()>) -> anyhow::Result<()> {
        let options = ServerOptions {
            memory_limit: self.memory_limit,
            ..ServerOptions::default()
        };
        let cors = re_grpc_server::cors_layer(&options.cors_allowed_origins);
        let proxy = MessageProxyServiceServer::new(MessageProxy::new(options))
            .max_decoding_message_size(re_grpc_server::MAX_DECODING_MESSAGE_SIZE)
            .max_encoding_message_size(re_grpc_server::MAX_ENCODING_MESSAGE_SIZE);
        let incoming =
            tonic::transport::server::TcpIncoming::from(self.listener).with_nodelay(Some(true));
        tonic::transport::Server::builder()
            .accept_http1(true)
            .layer(cors)
            .layer(tonic_web::GrpcWebLayer::new())
            .add_service(proxy)
            .serve_with_incoming_shutdown(incoming, stop)
            .await
            .context("serving the Rerun gRPC endpoint")
    }
}
