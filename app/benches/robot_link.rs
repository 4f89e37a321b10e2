//! The robot link's relay against a bare WebSocket forwarder, side by side in one run.
//!
//! - Throughput: a producer publishes sequenced messages on a topic and a subscriber reads
//!   them, at most 500 in flight (a consumer that keeps up); messages/s, and whether every one
//!   arrived in order.
//! - Latency at 100 Hz: the producer publishes its send time every 10 ms; the subscriber's
//!   receive time minus it, p50 / p99 over the run.
//!
//! The baseline is the least a relay can do: a tokio-tungstenite server that forwards every
//! text frame of the producer's connection to the subscriber's, parsing nothing. `umr robot`
//! parses the operation, routes it through the hub and the subscriber's bounded queue, and
//! writes it out again as a `publish`.
//!
//! `cargo bench -p umr_app --bench robot_link` (add `-- --quick` for a short run).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::needless_pass_by_value,
    clippy::manual_assert,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss
)]

use std::net::TcpStream;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use futures_util::{SinkExt, StreamExt};
use serde_json::{Value, json};
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};
use umr_app::robot_server::{RobotServer, ServerConfig};

type Socket = WebSocket<MaybeTlsStream<TcpStream>>;

fn connect(url: &str) -> Socket {
    let (ws, _) = tungstenite::connect(url).unwrap();
    if let MaybeTlsStream::Plain(s) = ws.get_ref() {
        s.set_nodelay(true).unwrap();
    }
    ws
}

/// A forwarder: the first connection is the subscriber, every text of the others goes to it.
fn bare_forwarder() -> (String, std::thread::JoinHandle<()>) {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    listener.set_nonblocking(true).unwrap();
    let url = format!("ws://{}", listener.local_addr().unwrap());
    let thread = std::thread::spawn(move || {
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .unwrap();
        runtime.block_on(async move {
            let listener = tokio::net::TcpListener::from_std(listener).unwrap();
            let (tx, mut rx) = tokio::sync::mpsc::channel::<String>(1000);
            let (sub, _) = listener.accept().await.unwrap();
            sub.set_nodelay(true).unwrap();
            let mut sub = tokio_tungstenite::accept_async(sub).await.unwrap();
            tokio::spawn(async move {
                while let Ok((stream, _)) = listener.accept().await {
                    stream.set_nodelay(true).unwrap();
                    let tx = tx.clone();
                    tokio::spawn(async move {
                        let mut ws = tokio_tungstenite::accept_async(stream).await.unwrap();
                        while let Some(Ok(Message::Text(t))) = ws.next().await {
                            if tx.send(t.as_str().to_owned()).await.is_err() {
                                break;
                            }
                        }
                    });
                }
            });
            while let Some(text) = rx.recv().await {
                if sub.send(Message::text(text)).await.is_err() {
                    break;
                }
            }
        });
    });
    (url, thread)
}

/// The next text frame that carries a number (the forwarder also passes on the advertise).
fn read(ws: &mut Socket) -> Value {
    loop {
        if let Message::Text(t) = ws.read().unwrap() {
            let v: Value = serde_json::from_str(t.as_str()).unwrap();
            if data(&v).is_u64() {
                return v;
            }
        }
    }
}

/// The payload of what the subscriber got: `msg.data` for a rosbridge `publish`, else `data`.
fn data(v: &Value) -> &Value {
    if v["op"] == "publish" {
        &v["msg"]["data"]
    } else {
        &v["data"]
    }
}

/// The subscriber's socket, subscribed (`umr robot`) or not (the forwarder).
fn subscriber(url: &str, subscribe: Option<&Value>) -> Socket {
    let mut sub = connect(url);
    if let Some(s) = subscribe {
        sub.send(Message::text(s.to_string())).unwrap();
    }
    std::thread::sleep(Duration::from_millis(100));
    sub
}

/// The producer's socket, with `/bench` advertised.
fn producer(url: &str) -> Socket {
    let mut producer = connect(url);
    let advertise = json!({"op": "advertise", "topic": "/bench", "type": "std_msgs/msg/UInt64"});
    producer.send(Message::text(advertise.to_string())).unwrap();
    producer
}

fn throughput(url: &str, subscribe: Option<Value>, total: u64) -> (f64, bool) {
    let mut sub = subscriber(url, subscribe.as_ref());
    let received = Arc::new(AtomicU64::new(0));
    let counter = Arc::clone(&received);
    let reader = std::thread::spawn(move || {
        let mut in_order = true;
        for i in 0..total {
            let v = read(&mut sub);
            in_order &= data(&v).as_u64() == Some(i);
            counter.store(i + 1, Ordering::Relaxed);
        }
        in_order
    });
    let mut producer = producer(url);
    let start = Instant::now();
    for i in 0..total {
        let wait = Instant::now();
        while i - received.load(Ordering::Relaxed) > 500 {
            std::thread::yield_now();
            if wait.elapsed() > Duration::from_secs(5) {
                panic!(
                    "the relay stalled at message {i}: {} received",
                    received.load(Ordering::Relaxed)
                );
            }
        }
        producer
            .send(Message::text(
                json!({"op": "publish", "topic": "/bench", "msg": {"data": i}}).to_string(),
            ))
            .unwrap();
    }
    let in_order = reader.join().unwrap();
    (total as f64 / start.elapsed().as_secs_f64(), in_order)
}

fn latency(url: &str, subscribe: Option<Value>, samples: usize) -> (f64, f64) {
    let mut sub = subscriber(url, subscribe.as_ref());
    let epoch = Instant::now();
    let reader = std::thread::spawn(move || {
        let mut latencies_ms = Vec::with_capacity(samples);
        for _ in 0..samples {
            let v = read(&mut sub);
            let sent_us = data(&v).as_u64().unwrap();
            let now_us = epoch.elapsed().as_micros() as u64;
            latencies_ms.push((now_us - sent_us) as f64 / 1e3);
        }
        latencies_ms
    });
    let mut producer = producer(url);
    let mut next = Instant::now();
    for _ in 0..samples {
        next += Duration::from_millis(10);
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
        let sent_us = epoch.elapsed().as_micros() as u64;
        producer
            .send(Message::text(
                json!({"op": "publish", "topic": "/bench", "msg": {"data": sent_us}}).to_string(),
            ))
            .unwrap();
    }
    let mut l = reader.join().unwrap();
    l.sort_by(f64::total_cmp);
    let pick = |q: f64| l[((l.len() - 1) as f64 * q).round() as usize];
    (pick(0.5), pick(0.99))
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let (total, samples) = if quick {
        (20_000, 300)
    } else {
        (100_000, 3000)
    };
    let subscribe = json!({"op": "subscribe", "topic": "/bench", "type": "std_msgs/msg/UInt64", "queue_length": 1000});

    let server = RobotServer::start(ServerConfig {
        listen: "127.0.0.1:0".parse().unwrap(),
        simulate: false,
        ..ServerConfig::default()
    })
    .unwrap();
    let (umr_rate, umr_order) = throughput(&server.url(), Some(subscribe.clone()), total);
    let (umr_p50, umr_p99) = latency(&server.url(), Some(subscribe), samples);
    let dropped = server.stats().dropped;
    drop(server);

    let (bare_url, _t1) = bare_forwarder();
    let (bare_rate, bare_order) = throughput(&bare_url, None, total);
    let (bare_url2, _t2) = bare_forwarder();
    let (bare_p50, bare_p99) = latency(&bare_url2, None, samples);

    println!("relay throughput, {total} sequenced messages, at most 500 in flight:");
    println!(
        "  umr robot       {umr_rate:>9.0} messages/s  (all in order: {umr_order}, dropped: {dropped})"
    );
    println!("  bare forwarder  {bare_rate:>9.0} messages/s  (all in order: {bare_order})");
    println!("loopback latency at 100 Hz, {samples} messages, p50 / p99:");
    println!("  umr robot       {umr_p50:.3} / {umr_p99:.3} ms");
    println!("  bare forwarder  {bare_p50:.3} / {bare_p99:.3} ms");
}
