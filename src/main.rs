use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = sphlab::cli::Cli::parse();
    match sphlab::cli::main_with(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
