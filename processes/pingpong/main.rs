//! dp-pingpong: the echo side of `dp bench`'s raw iceoryx2 ping-pong, started by `dp bench`.

fn main() -> std::process::ExitCode {
    dp_pipeline::bench::peer_main()
}
