//! `radae-nav`: the command-line entry point.

use clap::{Args, Parser, Subcommand};
use radae_nav::experiment::config::Policy;
use radae_nav::experiment::config::{parse_models, ExperimentConfig};
use radae_nav::method::{Method, NavOverrides, Tuning};
use std::path::PathBuf;
use std::process::ExitCode;

/// Self-supervised visual navigation with a growing deep network (RA-DAE).
#[derive(Parser, Debug)]
#[command(name = "radae-nav", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the paper's experiment (section 5) on the embedded simulator.
    Experiment(Box<ExperimentArgs>),
    /// Time the learning core: one SGD step and one episode of each model.
    Bench(BenchArgs),
    /// Record ROS 2 topics (DDS) into a rosbag2 bag directory in MCAP.
    Record(RecordArgs),
    /// Run the learner offline on a recorded run (ROS 1 .bag, or ROS 2 MCAP bag dir/file).
    Replay(ReplayArgs),
    /// Draw a node checkpoint's filters: filters_layerN.png per hidden layer.
    Filters(FiltersArgs),
    /// Assemble the partial directories of `experiment --shard I/N` into the whole
    /// experiment's files.
    Merge(MergeArgs),
}

#[derive(Args, Debug)]
struct MergeArgs {
    /// Output directory for results.json, episodes.csv and the figures.
    out: PathBuf,
    /// The partial directories, one per shard (1/N ... N/N, in any order).
    #[arg(required = true)]
    parts: Vec<PathBuf>,
}

fn merge(a: MergeArgs) -> Result<(), String> {
    let res = radae_nav::experiment::merge(&a.out, &a.parts)?;
    print_warnings(&res);
    print!("{}", radae_nav::experiment::results::table(&res));
    println!("wrote {}", a.out.display());
    Ok(())
}

/// The runs' warnings (a recording or a figure that failed) on stderr.
fn print_warnings(res: &radae_nav::experiment::results::Results) {
    for r in &res.runs {
        for w in &r.warnings {
            eprintln!("radae-nav: warning: {} seed {}: {w}", r.model, r.seed);
        }
    }
}

#[derive(Args, Debug)]
struct FiltersArgs {
    /// A checkpoint radae_node saved (its `checkpoint` parameter).
    checkpoint: PathBuf,
    /// Directory for filters_layer1.png, filters_layer2.png, ... (created if missing).
    #[arg(long, short)]
    out: PathBuf,
}

fn filters(a: FiltersArgs) -> Result<(), String> {
    use radae_nav::learn::{checkpoint, visualize};
    let model = checkpoint::load(&a.checkpoint).map_err(|e| match e {
        // Its message already names the file.
        checkpoint::CheckpointError::Io { .. } => e.to_string(),
        _ => format!("{}: {e}", a.checkpoint.display()),
    })?;
    let net = model.network();
    if net.layers().is_empty() {
        // Logistic regression: the heads read the image directly; there is no layer to draw.
        println!(
            "{}: a {} model has no hidden layers; no filters written",
            a.checkpoint.display(),
            model.config().kind.name()
        );
        return Ok(());
    }
    let paths = visualize::write_filters(net, &a.out, &visualize::FilterOptions::default())
        .map_err(|e| e.to_string())?;
    for p in paths {
        println!("wrote {}", p.display());
    }
    Ok(())
}

#[derive(Args, Debug)]
struct RecordArgs {
    /// The bag directory to create (must not exist or be empty).
    #[arg(long, short)]
    out: PathBuf,
    /// Stop after this many seconds (default: until SIGINT/SIGTERM).
    #[arg(long)]
    duration: Option<f64>,
    /// Print each topic as it is discovered.
    #[arg(long, short)]
    verbose: bool,
    /// Topics to record (default: every ROS topic discovered).
    topics: Vec<String>,
}

fn record(a: RecordArgs) -> Result<(), String> {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, Ordering::SeqCst)).map_err(|e| e.to_string())?;
    let duration = match a.duration {
        Some(d) if !(d.is_finite() && d > 0.0) => {
            return Err(format!(
                "--duration {d}: must be a positive number of seconds"
            ))
        }
        d => d.map(std::time::Duration::from_secs_f64),
    };
    let opts = radae_nav::bag::record::RecordOptions {
        out: a.out,
        duration,
        topics: a.topics,
        verbose: a.verbose,
    };
    let summary = radae_nav::bag::record::record(&opts, &stop).map_err(|e| e.to_string())?;
    print!("{}", summary.table());
    Ok(())
}

#[derive(Args, Debug)]
struct ReplayArgs {
    /// A ROS 1 bag file, a rosbag2 bag directory (MCAP), or an .mcap file.
    bag: PathBuf,
    /// The learner: radae, sdae or lr.
    #[arg(long, value_enum, default_value_t = Policy::Radae)]
    model: Policy,
    /// Hidden layers of RA-DAE and SDAE.
    #[arg(long, default_value_t = 3)]
    layers: usize,
    /// The method the learner is built for: dense or paper (as the run's; a bag recorded
    /// with `--method paper` replays with `--method paper`).
    #[arg(long, value_enum, default_value_t = Method::Dense)]
    method: Method,
    /// Seed of the learner.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Camera topic (default: the bag's only Image topic, or the one ending in image_raw).
    #[arg(long)]
    image_topic: Option<String>,
    /// Also write results.json, episodes.csv, the figures and classifications.png here.
    #[arg(long)]
    out: Option<PathBuf>,
}

fn replay(a: ReplayArgs) -> Result<(), String> {
    let opts = radae_nav::experiment::replay::ReplayOptions {
        model: a.model,
        layers: a.layers,
        seed: a.seed,
        image_topic: a.image_topic,
        method: a.method,
        tuning: Default::default(),
    };
    let report = radae_nav::experiment::replay::replay(&a.bag, &opts)?;
    print!("{}", report.text());
    if let Some(out) = a.out {
        radae_nav::experiment::output::write_all(&out, &report.results)
            .and_then(|()| {
                let title = format!("replay, {} seed {}", a.model, a.seed);
                report.classifications.write(
                    &out.join(radae_nav::experiment::classifications::FILE_NAME),
                    &title,
                )
            })
            .map_err(|e| format!("writing {}: {e}", out.display()))?;
        println!("wrote {}", out.display());
    }
    Ok(())
}

#[derive(Args, Debug)]
struct BenchArgs {
    /// Print one JSON object only (the default prints a short summary on stderr too).
    #[arg(long)]
    json: bool,
    /// Timed SGD steps.
    #[arg(long, default_value_t = 400)]
    steps: usize,
    /// Timed episodes per model (after eta1 + 1 untimed ones).
    #[arg(long, default_value_t = 24)]
    episodes: usize,
    /// Decision images per episode.
    #[arg(long, default_value_t = 20)]
    images: usize,
}

fn bench(a: BenchArgs) -> Result<(), String> {
    let opts = radae_nav::bench::BenchOptions {
        steps: a.steps,
        episodes: a.episodes,
        images_per_episode: a.images.max(1),
        ..Default::default()
    };
    let report = radae_nav::bench::run(&opts);
    let text = serde_json::to_string(&report).map_err(|e| e.to_string())?;
    if !a.json {
        eprintln!("{}", bench_summary(&report));
    }
    println!("{text}");
    Ok(())
}

/// The bench's headline figures as a few lines: the peak, the step's and radae3's
/// episode's rates against it.
fn bench_summary(r: &radae_nav::bench::BenchReport) -> String {
    let pct = |x: Option<f64>| x.map_or("-".to_string(), |f| format!("{:.0} %", 100.0 * f));
    let ep = |name: &str| {
        format!(
            "{name} {:.2} ms ({:.2} CPU), {:.1} GFLOP/s, {} of peak",
            r.episode_ms[name],
            r.episode_cpu_ms[name],
            r.episode_gflops[name],
            pct(r.episode_fraction_of_peak.get(name).copied())
        )
    };
    format!(
        "peak (AVX2 FMA, one core, measured): {}\nsgd step {:.3} ms ({:.3} CPU), {:.1} GFLOP/s, {} of peak\n{}\n{}\nepisode ms: {:?}",
        r.peak_gflops.map_or("-".to_string(), |p| format!("{p:.1} GFLOP/s")),
        r.sgd_step_ms,
        r.sgd_step_cpu_ms,
        r.sgd_step_gflops,
        pct(r.fraction_of_peak),
        ep("radae3"),
        ep("radae3_dense"),
        r.episode_ms
    )
}

#[derive(Args, Debug)]
struct ExperimentArgs {
    /// Built-in world (indoor, office, outdoor) or the path of a JSON map file.
    #[arg(long, default_value = "indoor")]
    world: String,
    /// Comma-separated policies: radae, sdae, lr, random, oracle.
    #[arg(long, default_value = "radae,sdae,lr,random,oracle")]
    models: String,
    /// Hidden layers of RA-DAE and SDAE: 3 (Table 1's deeper row) or 1.
    #[arg(long, default_value_t = 3)]
    layers: usize,
    /// Episodes (moves) per run.
    #[arg(long, default_value_t = 500)]
    episodes: usize,
    /// Comma-separated seeds; one run per model per seed.
    #[arg(long, default_value = "1,2,3,4,5", value_delimiter = ',')]
    seeds: Vec<u64>,
    /// Start location (1-based; Table 1 has two).
    #[arg(long, default_value_t = 1)]
    start: usize,
    /// Output directory for results.json, episodes.csv and the figures.
    #[arg(long, default_value = "out/experiment")]
    out: PathBuf,
    /// Worker threads (default: the machine's cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Record one run as a rosbag2 MCAP bag in OUT/bag_MODEL_seedSEED: camera, scan, odom,
    /// tf, actions, move statuses, bumps and episode results (SEED: the first seed).
    #[arg(long, value_name = "MODEL[:SEED]")]
    record: Option<String>,
    /// Run only the I-th of N shares of the (model, seed) runs and write a partial output
    /// directory; `radae-nav merge OUT PART...` assembles the shards' directories.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// With --record: record only the first N episodes (2.3-2.7 MB each).
    #[arg(long, value_name = "N", requires = "record")]
    record_episodes: Option<usize>,
    /// The method: dense (laser labels for every move, escape, greedy selection, tuned
    /// training) or paper (Algorithm 1 and eq. 5 as published). The flags below override it.
    #[arg(long, value_enum, default_value_t = Method::Dense)]
    method: Method,
    /// The navigation loop's single settings.
    #[command(flatten)]
    nav: NavOverrides,
    /// The learners' single training settings.
    #[command(flatten)]
    tuning: Tuning,
}

fn experiment(a: ExperimentArgs) -> Result<(), String> {
    let method = a.method;
    let nav = a.nav.apply(method);
    let record = match &a.record {
        Some(r) => {
            let mut r: radae_nav::experiment::config::RecordRun =
                r.parse()
                    .map_err(|e: radae_nav::experiment::config::ExperimentConfigError| {
                        format!("--record {r}: {e}")
                    })?;
            r.episodes = a.record_episodes;
            Some(r)
        }
        None => None,
    };
    let cfg = ExperimentConfig {
        world: a.world,
        start: a.start,
        models: parse_models(&a.models).map_err(|e| e.to_string())?,
        layers: a.layers,
        episodes: a.episodes,
        seeds: a.seeds,
        jobs: a
            .jobs
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
        record,
        nav,
        method,
        tuning: a.tuning,
    };
    if let Some(shard) = &a.shard {
        let shard: radae_nav::experiment::shard::Shard = shard.parse()?;
        let (runs, total) = radae_nav::experiment::run_shard(&cfg, shard, &a.out, !a.quiet)?;
        for r in &runs {
            for w in &r.warnings {
                eprintln!("radae-nav: warning: {} seed {}: {w}", r.model, r.seed);
            }
        }
        let names: Vec<String> = runs
            .iter()
            .map(|r| format!("{} seed {}", r.model, r.seed))
            .collect();
        println!(
            "shard {shard}: {} of {total} runs ({}) in {}; assemble the shards with `radae-nav merge OUT PART...`",
            runs.len(),
            names.join(", "),
            a.out.join(radae_nav::experiment::shard::PART_FILE).display()
        );
        return Ok(());
    }
    let res = radae_nav::experiment::run(&cfg, &a.out, !a.quiet)?;
    print_warnings(&res);
    if let Some((model, seed)) = cfg.recorded_run() {
        let r = cfg.record.as_ref().expect("a recorded run");
        let dir = a.out.join(r.dir_name(seed));
        if dir.is_dir() {
            println!("recorded {model} seed {seed} in {}", dir.display());
        }
    }
    print!("{}", radae_nav::experiment::results::table(&res));
    println!("wrote {}", a.out.display());
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if !matches!(cli.command, Command::Record(_)) {
        // `radae-nav replay BAG | head` should end quietly when the reader goes away, as
        // other command-line tools do, not panic in println!: restore SIGPIPE's default
        // action, which Rust's runtime sets to ignore. Not for `record`, whose sockets
        // must see EPIPE as an error rather than end the process.
        // SAFETY: called before any thread exists; SIG_DFL is a valid disposition.
        unsafe {
            libc::signal(libc::SIGPIPE, libc::SIG_DFL);
        }
    }
    let r = match cli.command {
        Command::Experiment(a) => experiment(*a),
        Command::Bench(a) => bench(a),
        Command::Record(a) => record(a),
        Command::Replay(a) => replay(a),
        Command::Filters(a) => filters(a),
        Command::Merge(a) => merge(a),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("radae-nav: {e}");
            ExitCode::FAILURE
        }
    }
}
