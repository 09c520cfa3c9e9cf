//! dp-controller: a process of the `dp run` pipeline (started by it; see docs/architecture.md).

fn main() -> std::process::ExitCode {
    dp_pipeline::roles::main(dp_msgs::Role::Controller)
}
