use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = sphlab::cli::Cli::parse();
    match sphlab::cli::main_with(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) if e.downcast_ref::<sphlab::progress::interrupt::Interrupted>().is_some() => {
            eprintln!("{e:#}");
            std::process::ExitCode::from(sphlab::progress::interrupt::EXIT_CODE)
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
