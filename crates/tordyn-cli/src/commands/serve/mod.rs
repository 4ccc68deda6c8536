//! `tordyn serve MODEL --control FILE`: the rig's measurement-control system (paper
//! sec. 2; issue 14; docs/protocol.md): a controller process running one strategy of the
//! control file over TCP, logging every exchange, with an optional monitoring page.

mod http;

use std::net::{SocketAddr, ToSocketAddrs};
use std::path::PathBuf;

use clap::Args;
use tordyn_core::control::file::OPEN_LOOP_OPTIMUM;
use tordyn_core::control::registry;
use tordyn_rig::log::FrameLog;
use tordyn_rig::server::{check_bind, Server, ServerConfig};
use tordyn_rig::session::Session;

use super::control::load_control;
use super::load_model;
use crate::InputError;

#[derive(Args)]
pub struct ServeArgs {
    /// Control file (TOML, docs/control-file.md): the loop, the strategy and `[serve]`.
    #[arg(long, value_name = "FILE")]
    pub control: PathBuf,
    /// Model file (TOML) the strategy is built for: the first argument, as in every command.
    #[arg(value_name = "MODEL", required_unless_present = "model_option")]
    pub model: Option<PathBuf>,
    /// The model file as an option (the older spelling, still accepted).
    #[arg(
        long = "model",
        value_name = "MODEL",
        hide = true,
        conflicts_with = "model"
    )]
    pub model_option: Option<PathBuf>,
    /// The control file's strategy to run (default: its first).
    #[arg(long, value_name = "NAME")]
    pub strategy: Option<String>,
    /// Address to listen on; anything but loopback needs --token.
    #[arg(long, default_value = "127.0.0.1:7878", value_name = "HOST:PORT")]
    pub listen: String,
    /// Shared secret every client's hello must carry (compared in constant time). Shows in
    /// `ps`: prefer --token-file or the environment variable TORDYN_TOKEN.
    #[arg(long, value_name = "T", conflicts_with = "token_file")]
    pub token: Option<String>,
    /// The shared secret from the first line of this file (not visible to other users).
    #[arg(long, value_name = "FILE")]
    pub token_file: Option<PathBuf>,
    /// Serve the monitoring page on this address (loopback only), e.g. 127.0.0.1:8080.
    #[arg(long, value_name = "HOST:PORT")]
    pub http: Option<String>,
    /// Register every exchange and event in this CSV log (docs/protocol.md, "The log").
    #[arg(long, value_name = "FILE")]
    pub log: Option<PathBuf>,
    /// Speak JSON lines instead of binary frames (for debugging by hand).
    #[arg(long)]
    pub json_lines: bool,
    /// Most simultaneous connections (controller and monitors).
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u16).range(1..=256))]
    pub max_connections: u16,
    /// Most monitors from one IP address [default: one fewer than the monitor slots,
    /// --max-connections - 2, so that another host can always watch].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..=256))]
    pub max_monitors_per_peer: Option<u16>,
    /// Poll the controlling connection without sleeping: one core stays busy while a
    /// controller is connected, and frames are answered without the scheduler's wake-up
    /// latency (docs/protocol.md, "Latency").
    #[arg(long)]
    pub busy_poll: bool,
    /// Pin the controlling connection's thread to this processor (0-based; Linux), e.g. one
    /// the rig's acquisition does not run on (docs/protocol.md, "Latency").
    #[arg(long, value_name = "N")]
    pub cpu: Option<usize>,
}

/// A processor index checked against the processors this process may use (an input error
/// otherwise): pinning to one it may not use would fail only when a controller connects.
pub fn processor(flag: &str, cpu: Option<usize>) -> anyhow::Result<Option<usize>> {
    let Some(c) = cpu else { return Ok(None) };
    // The set, not a count: under a cpuset or `taskset -c 2,3` the processors are 2 and 3.
    let allowed = tordyn_rig::affinity::allowed_processors()
        .map_err(|e| InputError(format!("{flag} {c}: {e}")))?;
    if !allowed.contains(&c) {
        return Err(InputError(format!(
            "{flag} {c}: this process may use processors {}",
            allowed
                .iter()
                .map(|p| p.to_string())
                .collect::<Vec<_>>()
                .join(",")
        ))
        .into());
    }
    Ok(Some(c))
}

/// `HOST:PORT` resolved to one address (an input error otherwise).
pub fn address(flag: &str, text: &str) -> anyhow::Result<SocketAddr> {
    text.to_socket_addrs()
        .map_err(|e| InputError(format!("{flag} {text}: {e} (expected HOST:PORT)")))?
        .next()
        .ok_or_else(|| InputError(format!("{flag} {text} resolves to no address")).into())
}

pub fn run(args: &ServeArgs) -> anyhow::Result<()> {
    let listen = address("--listen", &args.listen)?;
    let cpu = processor("--cpu", args.cpu)?;
    let token = super::token::resolve(args.token.as_deref(), args.token_file.as_ref())?;
    check_bind(&listen, token.as_deref()).map_err(InputError)?;
    let http = args
        .http
        .as_deref()
        .map(|h| address("--http", h))
        .transpose()?;
    if let Some(h) = http {
        if !h.ip().is_loopback() {
            return Err(InputError(format!(
                "--http {h}: the monitoring page has no authentication and is served on loopback only"
            ))
            .into());
        }
    }
    let model_path = args
        .model
        .as_ref()
        .or(args.model_option.as_ref())
        .ok_or_else(|| {
            InputError("serve needs the model file: tordyn serve MODEL --control FILE".into())
        })?;
    let file_model = load_model(model_path)?;
    let control = load_control(&args.control)?;
    let model = control
        .model_with_sensors(&file_model)
        .map_err(InputError)?;
    let entry = match &args.strategy {
        None => &control.strategies[0],
        Some(name) => control
            .strategies
            .iter()
            .find(|s| &s.name == name)
            .ok_or_else(|| {
                let names: Vec<&str> = control.strategies.iter().map(|s| s.name.as_str()).collect();
                InputError(format!(
                    "--strategy {name}: {} has no such strategy (it has: {})",
                    control.file,
                    names.join(", ")
                ))
            })?,
    };
    // The strategy's own loop (a `constant` holds its current from before t = 0), as
    // `tordyn control` runs it: the accept tells the client that initial current.
    let settings = tordyn_core::control::runs::loop_for_strategy(
        &control,
        entry,
        &control.loop_for(&model),
        model.dampers.len(),
    );
    let strategy = registry::build(entry, &model, &settings)
        .map_err(|e| InputError(format!("{}: {e}", control.at(entry.place))))?;
    let safe_at = control
        .serve
        .safe_current_at
        .map_or(control.file.clone(), |p| control.at(p));
    let mut session = Session::new(&model, &settings, strategy, &control.serve, token.clone())
        .map_err(|e| InputError(format!("{safe_at}: {e}")))?;
    if control.serve.open_loop_optimum {
        // `tordyn optimize MODEL`'s optimum, on the model file as that command reads it (the
        // loop's extra sensors would not change it, but the same input gives the same bits).
        let (currents, _) = super::optimize::default_optimum_currents(model_path, &file_model)
            .map_err(|e| {
                InputError(format!(
                    "{safe_at}: safe_current_a = \"{OPEN_LOOP_OPTIMUM}\": {e:#}"
                ))
            })?;
        session
            .set_safe_current_a(&currents, OPEN_LOOP_OPTIMUM)
            .map_err(|e| {
                InputError(format!(
                    "{safe_at}: safe_current_a = \"{OPEN_LOOP_OPTIMUM}\": {e}"
                ))
            })?;
    }
    let safe: Vec<String> = session
        .accept()
        .dampers
        .iter()
        .zip(session.safe_current_a())
        .map(|(d, i)| format!("{d}={i} A"))
        .collect();
    let safe = format!("{} {}", session.safe_current_source(), safe.join(" "));
    let safe_line = if control.serve.open_loop_optimum {
        safe.clone()
    } else {
        format!("{} A", control.serve.safe_current_a)
    };
    let log = match &args.log {
        Some(p) => {
            let log = FrameLog::create(p, session.accept())
                .map_err(|e| anyhow::anyhow!("cannot create the log {}: {e}", p.display()))?;
            // Before the first frame: what a frame's status `safe-*` commanded.
            log.event(0, "safe-current", &safe);
            Some(log)
        }
        None => None,
    };
    let mut config = ServerConfig::new(listen);
    config.token = token;
    config.json_lines = args.json_lines;
    config.max_connections = args.max_connections as usize;
    config.max_monitors_per_peer = args.max_monitors_per_peer.map(usize::from);
    config.busy_poll = args.busy_poll;
    config.controller_cpu = cpu;
    config.silent_periods = control.serve.silent_periods;
    let sensors: Vec<String> = session
        .accept()
        .sensors
        .iter()
        .map(|s| format!("{} [{}]", s.name, s.unit))
        .collect();
    let server = Server::bind(config, session, log).map_err(|e| anyhow::anyhow!(e))?;
    // A server stopped by a signal says so in its log, as its last row, synced: registered
    // before the start-up line, which tells a supervisor that the server is up.
    let live = server.live();
    crate::output::temporary::on_interrupt_run(move |signal| {
        live.log_event("stop", &format!("stopped by {signal}"));
    });
    let bound = server.local_addr()?;
    println!(
        "tordyn serve: strategy `{}` ({}) at {} Hz on {bound}{}; sensors {}; safe current {} after {} silent periods",
        entry.name,
        entry.kind,
        settings.sampling_hz,
        if args.json_lines { " (JSON lines)" } else { "" },
        sensors.join(", "),
        safe_line,
        control.serve.silent_periods
    );
    if let Some(h) = http {
        let bound_http = http::spawn(h, server.live())?;
        println!("monitoring page: http://{bound_http}/");
    }
    server.run();
    Ok(())
}
