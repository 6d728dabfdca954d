use clap::{CommandFactory, FromArgMatches};

/// Out of memory is one line and exit 1, not SIGABRT (see `rigidseg::oom`).
#[global_allocator]
static ALLOCATOR: rigidseg::oom::Allocator = rigidseg::oom::Allocator;

fn main() {
    rigidseg::threads::hook_setup_failures();
    let cli = match parse() {
        Ok(cli) => cli,
        Err(e) => usage_error(e),
    };
    let result = rigidseg::cli::run(cli);
    // Output locks (and directories created for an output that never came) go either way.
    rigidseg::io::output::release_all();
    if let Err(e) = result {
        if e.is_stdout_closed() {
            return;
        }
        eprintln!("rigidseg: error: {e}");
        std::process::exit(1);
    }
}

/// Parses the command line. Negative numbers are values (`--t1 -1` reaches the tool's own check)
/// and a usage error is one line, like every other error.
fn parse() -> Result<rigidseg::cli::Cli, clap::Error> {
    let command = rigidseg::cli::Cli::command()
        .allow_negative_numbers(true)
        .mut_subcommands(|c| c.allow_negative_numbers(true));
    let matches = command.try_get_matches()?;
    rigidseg::cli::Cli::from_arg_matches(&matches)
}

/// Help and version print as clap prints them; a usage error becomes one line.
fn usage_error(e: clap::Error) -> ! {
    use clap::error::ErrorKind;
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        e.exit()
    }
    let text = e.render().to_string();
    let first = text.lines().next().unwrap_or_default();
    let first = first.strip_prefix("error: ").unwrap_or(first);
    eprintln!("rigidseg: error: {first} (see --help)");
    std::process::exit(2)
}
