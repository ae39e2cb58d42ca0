//! Fuzzing on the stable toolchain: a seeded, deterministic mutation loop over the shipped
//! scenarios and configs, the shared CommonRoad and RiskBench files and the prediction sample,
//! running every reader and the cheap pipelines in-process.
//!
//! `cargo run --release --example fuzz -- --minutes M [--seed S] [--jobs J] [--crashes DIR]`
//!
//! The supervisor runs `J` worker processes (this program with `--worker`) under a memory limit.
//! A worker announces each iteration on stdout before running it and catches panics; the
//! supervisor notices aborts (the worker dies) and hangs (an iteration computing for over
//! `--limit` seconds of CPU time, default 5, or blocked for 20 times that: the worker is killed), regenerates the input from the seed and the iteration number,
//! writes it to the crash folder and restarts the worker after it. Exit code 1 when anything was
//! found.

mod mutate;
mod targets;

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Write};
use std::panic::AssertUnwindSafe;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use targets::{Corpus, Kind};

struct Args {
    minutes: f64,
    seed: u64,
    jobs: u64,
    crashes: PathBuf,
    limit: f64,
    mem_mb: u64,
    shared: PathBuf,
    /// Worker mode: first iteration and stride.
    worker: Option<(u64, u64)>,
    /// Run one iteration in-process and print its outcome (to reproduce a finding).
    replay: Option<u64>,
}

fn args() -> Args {
    let mut a = Args {
        minutes: 1.0,
        seed: 1,
        jobs: 1,
        crashes: PathBuf::from("target/fuzz-crashes"),
        limit: 5.0,
        mem_mb: 3000,
        shared: PathBuf::from("../shared/data"),
        worker: None,
        replay: None,
    };
    let v: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    let val = |i: usize| -> &str { v.get(i + 1).map(String::as_str).unwrap_or_else(|| usage()) };
    while i < v.len() {
        let num = |s: &str| s.parse::<f64>().unwrap_or_else(|_| usage());
        match v[i].as_str() {
            "--minutes" => a.minutes = num(val(i)),
            "--seed" => a.seed = num(val(i)) as u64,
            "--jobs" => a.jobs = (num(val(i)) as u64).max(1),
            "--crashes" => a.crashes = PathBuf::from(val(i)),
            "--limit" => a.limit = num(val(i)),
            "--mem-mb" => a.mem_mb = num(val(i)) as u64,
            "--shared" => a.shared = PathBuf::from(val(i)),
            "--replay" => a.replay = Some(num(val(i)) as u64),
            "--worker" => {
                let (s, t) = val(i).split_once('/').unwrap_or_else(|| usage());
                a.worker = Some((num(s) as u64, num(t) as u64));
            }
            _ => usage(),
        }
        i += 2;
    }
    a
}

fn usage() -> ! {
    eprintln!(
        "usage: fuzz [--minutes M] [--seed S] [--jobs J] [--crashes DIR] [--limit SECONDS] [--mem-mb MB] \
         [--shared DIR] [--replay ITERATION]"
    );
    std::process::exit(2)
}

fn main() {
    let a = args();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let corpus = Corpus::load(&root, &a.shared);
    if let Some((start, stride)) = a.worker {
        worker(&corpus, a.seed, start, stride);
    } else if let Some(i) = a.replay {
        let (kind, name, text, mut rng) = corpus.input(a.seed, i);
        println!("iteration {i}: {} from {name}, {} bytes", kind.name(), text.len());
        println!("stages: {:?}", targets::run(&corpus, kind, &name, &text, &mut rng));
    } else {
        std::process::exit(supervise(&a, &corpus));
    }
}

static PLACE: std::sync::Mutex<String> = std::sync::Mutex::new(String::new());

/// Worker: iterations start, start + stride, ... until killed. Protocol on stdout, one line each:
/// `> i` before iteration i, `< i kind stage,stage` after it, `! i message` for a panic.
fn worker(corpus: &Corpus, seed: u64, start: u64, stride: u64) {
    // The panic's place, for the report (the default hook's output is not read).
    std::panic::set_hook(Box::new(|info| {
        if let Some(l) = info.location() {
            *PLACE.lock().unwrap_or_else(|e| e.into_inner()) = format!("{}:{}", l.file(), l.line());
        }
    }));
    let mut out = std::io::stdout().lock();
    let mut i = start;
    loop {
        let (kind, name, text, mut rng) = corpus.input(seed, i);
        let _ = writeln!(out, "> {i}");
        let _ = out.flush();
        match std::panic::catch_unwind(AssertUnwindSafe(|| targets::run(corpus, kind, &name, &text, &mut rng))) {
            Ok(stages) => {
                let _ = writeln!(out, "< {i} {} {}", kind.name(), stages.join(","));
            }
            Err(e) => {
                let msg = e
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                let place = PLACE.lock().map(|p| p.clone()).unwrap_or_default();
                let _ = writeln!(out, "! {i} {place}: {}", msg.split_whitespace().collect::<Vec<_>>().join(" "));
                let _ = writeln!(out, "< {i} {} parse", kind.name());
            }
        }
        i += stride;
    }
}

/// A line from a worker, or its end.
enum Event {
    Start(usize, u64),
    Done(usize, String),
    Panic(u64, String),
    Exit(usize),
}

struct Slot {
    child: Child,
    /// The iteration running, since when, and the worker's CPU time then.
    current: Option<(u64, Instant, f64)>,
    last: u64,
}

fn spawn(a: &Args, start: u64, k: usize, tx: &mpsc::Sender<Event>) -> Child {
    let exe = std::env::current_exe().expect("the fuzzer knows its own path");
    // The memory limit makes a huge allocation fail (an abort) instead of swapping the machine.
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {}; exec \"$0\" \"$@\"", a.mem_mb * 1024))
        .arg(exe)
        .args(["--worker", &format!("{start}/{}", a.jobs), "--seed", &a.seed.to_string()])
        .args(["--shared", &a.shared.display().to_string()])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("cannot start a fuzz worker");
    let stdout = child.stdout.take().expect("piped stdout");
    let tx = tx.clone();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            let mut parts = line.splitn(3, ' ');
            let (tag, i) = (parts.next().unwrap_or(""), parts.next().and_then(|s| s.parse().ok()).unwrap_or(0));
            let rest = parts.next().unwrap_or("").to_string();
            let ev = match tag {
                ">" => Event::Start(k, i),
                "<" => Event::Done(k, rest),
                "!" => Event::Panic(i, rest),
                _ => continue,
            };
            if tx.send(ev).is_err() {
                return;
            }
        }
        let _ = tx.send(Event::Exit(k));
    });
    child
}

/// The CPU time a worker has used so far [s] (user + system, from /proc on Linux); NaN elsewhere.
fn cpu_seconds(child: &Child) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{}/stat", child.id())).unwrap_or_default();
    // Fields after the command name (which may hold spaces, in parentheses): utime is the 12th
    // and stime the 13th of them, in clock ticks (100 per second on Linux).
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<f64> = rest.split_whitespace().map(|x| x.parse().unwrap_or(f64::NAN)).collect();
    match (f.get(11), f.get(12)) {
        (Some(u), Some(s)) => (u + s) / 100.0,
        _ => f64::NAN,
    }
}

/// The time an iteration has taken: the worker's CPU time since it started where the system
/// reports it, else the wall time.
fn spent(child: &Child, since: Instant, cpu_then: f64) -> f64 {
    let busy = cpu_seconds(child) - cpu_then;
    if busy.is_finite() {
        busy
    } else {
        since.elapsed().as_secs_f64()
    }
}

/// Writes a finding's input and what happened; returns the file written.
fn record(a: &Args, corpus: &Corpus, i: u64, what: &str, message: &str) -> PathBuf {
    let (kind, name, text, _) = corpus.input(a.seed, i);
    let _ = std::fs::create_dir_all(&a.crashes);
    let path = a.crashes.join(format!("{what}-{}-{i}.{}", kind.name(), kind.extension()));
    let _ = std::fs::write(&path, &text);
    let note = format!("{what} at iteration {i} (seed {}), from {name}: {message}\n", a.seed);
    let _ = std::fs::write(path.with_extension("txt"), &note);
    eprint!("FOUND {note}");
    path
}

fn supervise(a: &Args, corpus: &Corpus) -> i32 {
    let started = Instant::now();
    let deadline = Duration::from_secs_f64(a.minutes * 60.0);
    let (tx, rx) = mpsc::channel();
    let mut slots: Vec<Slot> = (0..a.jobs as usize)
        .map(|k| Slot { child: spawn(a, k as u64, k, &tx), current: None, last: k as u64 })
        .collect();
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let mut inputs: BTreeMap<&'static str, u64> = BTreeMap::new();
    let (mut panics, mut aborts, mut hangs, mut slowest) = (0u64, 0u64, 0u64, 0.0f64);
    let mut last_report = Instant::now();
    let total = |c: &BTreeMap<&str, u64>| c.values().sum::<u64>();
    eprintln!(
        "fuzzing for {} min, seed {}, {} worker(s); findings go to {}",
        a.minutes,
        a.seed,
        a.jobs,
        a.crashes.display()
    );
    while started.elapsed() < deadline {
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(Event::Start(k, i)) => {
                slots[k].current = Some((i, Instant::now(), cpu_seconds(&slots[k].child)));
                slots[k].last = i;
            }
            Ok(Event::Done(k, rest)) => {
                if let Some((_, t, cpu)) = slots[k].current.take() {
                    slowest = slowest.max(spent(&slots[k].child, t, cpu));
                }
                let (kind, stages) = rest.split_once(' ').unwrap_or((&rest, ""));
                let kind = Kind::ALL.into_iter().find(|x| x.name() == kind).map_or("?", |x| x.name());
                *inputs.entry(kind).or_default() += 1;
                for s in stages.split(',').filter(|s| !s.is_empty()) {
                    *counts.entry(format!("{kind} {s}")).or_default() += 1;
                }
            }
            Ok(Event::Panic(i, msg)) => {
                panics += 1;
                record(a, corpus, i, "panic", &msg);
            }
            Ok(Event::Exit(k)) => {
                // Died in the middle of an iteration: an abort (stack overflow, allocation failure).
                let _ = slots[k].child.wait();
                let next = slots[k].last + a.jobs;
                if let Some((i, _, _)) = slots[k].current.take() {
                    aborts += 1;
                    record(a, corpus, i, "abort", "the process died");
                }
                slots[k] = Slot { child: spawn(a, next, k, &tx), current: None, last: next };
            }
            Err(_) => {}
        }
        for slot in &mut slots {
            if let Some((i, t, cpu)) = slot.current {
                // A hang is an input that computes for longer than the limit; a worker starved of
                // the CPU by other jobs on the machine is not hanging (but one blocked for 20
                // limits is).
                let (busy, waited) = (spent(&slot.child, t, cpu), t.elapsed().as_secs_f64());
                if busy > a.limit || waited > 20.0 * a.limit {
                    hangs += 1;
                    let what = format!("still running after {busy:.1} s of CPU ({waited:.1} s)");
                    record(a, corpus, i, "hang", &what);
                    // Its reader thread reports an Exit, which restarts it after the hang.
                    slot.current = None;
                    slot.last = i;
                    let _ = slot.child.kill();
                }
            }
        }
        if last_report.elapsed() > Duration::from_secs(60) {
            last_report = Instant::now();
            let n = total(&inputs);
            eprintln!(
                "{:.1} min: {n} inputs ({:.0}/s), {panics} panics, {aborts} aborts, {hangs} hangs",
                started.elapsed().as_secs_f64() / 60.0,
                n as f64 / started.elapsed().as_secs_f64()
            );
        }
    }
    for s in &mut slots {
        let _ = s.child.kill();
        let _ = s.child.wait();
    }
    let secs = started.elapsed().as_secs_f64();
    let n = total(&inputs);
    println!("fuzz: seed {}, {:.1} min, {} worker(s)", a.seed, secs / 60.0, a.jobs);
    println!("inputs per kind:");
    for (k, c) in &inputs {
        println!("  {k:<12} {c:>10}");
    }
    println!("executions per kind and stage:");
    for (k, c) in &counts {
        println!("  {k:<24} {c:>10}");
    }
    println!(
        "total: {n} inputs, {} executions, {:.0} inputs/s; slowest input {slowest:.2} s",
        total(&counts.iter().map(|(k, v)| (k.as_str(), *v)).collect()),
        n as f64 / secs
    );
    println!("found: {panics} panics, {aborts} aborts, {hangs} hangs over {} s", a.limit);
    i32::from(panics + aborts + hangs > 0)
}
