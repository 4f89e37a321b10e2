//! The robot link's soak: 100 000 sequenced messages through `umr robot`'s relay to a consumer
//! that keeps up, none lost or reordered. A test binary of its own, so that its load never
//! delays the heartbeats of the fault tests in `robot_link.rs`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use serde_json::json;
use umr_app::robot_server::{RobotServer, ServerConfig};
use umr_tests::rosbridge_client::Raw;

fn server(config: ServerConfig) -> RobotServer {
    RobotServer::start(ServerConfig {
        listen: "127.0.0.1:0".parse().unwrap(),
        ..config
    })
    .unwrap()
}

#[test]
fn soak_100k_sequenced_messages_arrive_all_in_order() {
    let server = server(ServerConfig {
        simulate: false,
        ..ServerConfig::default()
    });
    let total: u64 = 100_000;
    let received = Arc::new(AtomicU64::new(0));
    let mut consumer = Raw::connect(&server.url());
    consumer.send(&json!({"op": "subscribe", "topic": "/soak", "type": "std_msgs/msg/UInt64", "queue_length": 1000}));
    std::thread::sleep(Duration::from_millis(100));
    let counter = Arc::clone(&received);
    let reader = std::thread::spawn(move || {
        let mut expected = 0;
        let mut out_of_order = 0;
        while expected < total {
            let Some(v) = consumer.wait(Duration::from_secs(10), |v| v["topic"] == "/soak") else {
                break;
            };
            consumer.seen.clear();
            if v["msg"]["data"].as_u64() != Some(expected) {
                out_of_order += 1;
            }
            expected += 1;
            counter.store(expected, Ordering::Relaxed);
        }
        (expected, out_of_order)
    });
    let mut producer = Raw::connect(&server.url());
    producer.send(&json!({"op": "advertise", "topic": "/soak", "type": "std_msgs/msg/UInt64"}));
    let start = Instant::now();
    for i in 0..total {
        // Keep the consumer keeping up: at most 500 in flight.
        while i - received.load(Ordering::Relaxed) > 500 {
            std::thread::yield_now();
        }
        producer.send(&json!({"op": "publish", "topic": "/soak", "msg": {"data": i}}));
    }
    let (got, out_of_order) = reader.join().unwrap();
    let elapsed = start.elapsed();
    assert_eq!((got, out_of_order), (total, 0), "lost or reordered");
    assert_eq!(server.stats().dropped, 0);
    println!(
        "soak: {total} messages in {:.2} s, {:.0} messages/s",
        elapsed.as_secs_f64(),
        total as f64 / elapsed.as_secs_f64()
    );
}
