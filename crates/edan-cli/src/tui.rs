//! Terminal views (crossterm): `edan status --watch`, a live view of the daemon, and
//! `edan teleop`, a raw-mode keyboard teleop with its key map on screen (in the manner of
//! teleop_twist_keyboard).

use crate::client::{self, Client, TeleopOut};
use anyhow::{Result, anyhow};
use crossterm::event::{self, Event as TermEvent, KeyCode, KeyEvent, KeyModifiers};
use crossterm::style::{Color, Print, ResetColor, SetForegroundColor, Stylize};
use crossterm::terminal::{self, Clear, ClearType, EnterAlternateScreen, LeaveAlternateScreen};
use crossterm::{cursor, execute, queue};
use edan_runtime::services::{self, topic};
use edan_runtime::*;
use std::io::{Write, stdout};
use std::process::ExitCode;
use std::time::{Duration, Instant};

struct Screen;
impl Screen {
    fn enter() -> Result<Screen> {
        terminal::enable_raw_mode()?;
        execute!(stdout(), EnterAlternateScreen, cursor::Hide)?;
        Ok(Screen)
    }
}
impl Drop for Screen {
    fn drop(&mut self) {
        let _ = execute!(stdout(), cursor::Show, LeaveAlternateScreen);
        let _ = terminal::disable_raw_mode();
    }
}

fn gauge(v: f64, max: f64, width: usize) -> String {
    let half = width / 2;
    let n = ((v / max).clamp(-1.0, 1.0) * half as f64).round() as i64;
    let mut s = vec![' '; width];
    s[half] = '|';
    if n > 0 {
        for c in s.iter_mut().skip(half + 1).take(n as usize) {
            *c = '█';
        }
    } else {
        for k in 0..(-n) as usize {
            s[half - 1 - k] = '█';
        }
    }
    s.into_iter().collect()
}

fn line(out: &mut impl Write, row: u16, text: &str, color: Option<Color>) -> Result<()> {
    queue!(out, cursor::MoveTo(0, row), Clear(ClearType::CurrentLine))?;
    match color {
        Some(c) => queue!(out, SetForegroundColor(c), Print(text), ResetColor)?,
        None => queue!(out, Print(text))?,
    }
    Ok(())
}

fn quit_key(k: &KeyEvent) -> bool {
    matches!(k.code, KeyCode::Char('q') | KeyCode::Esc) || (k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL))
}

fn draw_state(out: &mut impl Write, row0: u16, s: &RobotState, l: &LoopStats, ns: &str) -> Result<u16> {
    let mut r = row0;
    let mut put = |out: &mut dyn Write, text: String, color: Option<Color>| -> Result<()> {
        let mut o = out;
        line(&mut o, r, &text, color)?;
        r += 1;
        Ok(())
    };
    put(out, format!("edan · namespace '{ns}' · tick {} · t = {:.2} s", s.stamp.tick, s.stamp.time_ns as f64 * 1e-9), Some(Color::Cyan))?;
    put(out, String::new(), None)?;
    let modes: Vec<String> = Mode::ALL.iter().map(|(m, n)| if *m as u8 == s.mode { format!("[{n}]") } else { format!(" {n} ") }).collect();
    put(out, format!("mode   {}   input drives: {}", modes.join(" "), client::manual_target_name(s.manual_target)), None)?;
    if let Some((task, state)) = client::task_names(s) {
        let outcome = client::outcome_name(s.task_outcome);
        let color = match s.task_outcome {
            1 => Some(Color::Green),
            2 => Some(Color::Red),
            _ => None,
        };
        put(out, format!("task   {task}: {state} ({outcome}), progress {:.3}", s.task_progress), color)?;
    }
    if s.estop == 1 {
        put(out, "EMERGENCY STOP latched — `edan reset` releases it".into(), Some(Color::Red))?;
    } else if s.fault != 0 {
        put(out, format!("FAULT: {} — `edan reset` clears it", client::fault_text(s)), Some(Color::Red))?;
    } else {
        put(out, "safety: ok".into(), Some(Color::Green))?;
    }
    put(out, String::new(), None)?;
    put(
        out,
        format!("chair  x {:+7.3} m   y {:+7.3} m   θ {:+7.1}°", s.chair_pose[0], s.chair_pose[1], s.chair_pose[2].to_degrees()),
        None,
    )?;
    put(out, format!("  v  {:+6.3} m/s   [{}]  cmd {:+6.3}", s.eta[0], gauge(s.eta[0], 1.0, 31), s.eta_cmd[0]), None)?;
    put(out, format!("  ω  {:+6.3} rad/s [{}]  cmd {:+6.3}", s.eta[1], gauge(s.eta[1], 1.0, 31), s.eta_cmd[1]), None)?;
    put(out, format!("  τ_b {:+7.1} N {:+7.1} N·m   h1 {:.3} m  h2 {:.3} m", s.tau_b[0], s.tau_b[1], s.h[0], s.h[1]), None)?;
    put(out, String::new(), None)?;
    put(
        out,
        format!(
            "hand   p [{:+.3} {:+.3} {:+.3}] m   target [{:+.3} {:+.3} {:+.3}]",
            s.ee_pose[0], s.ee_pose[1], s.ee_pose[2], s.ee_target[0], s.ee_target[1], s.ee_target[2]
        ),
        None,
    )?;
    put(
        out,
        format!("       user distance {:.3} m   grasp {}   head-switch presses {}", s.user_distance, s.grasp, s.head_switch_presses),
        None,
    )?;
    let tau: Vec<String> = s.tau_cmd.iter().map(|t| format!("{t:+6.1}")).collect();
    put(out, format!("τ_cmd  {} N·m", tau.join(" ")), None)?;
    let ext: Vec<String> = s.tau_ext.iter().map(|t| format!("{t:+6.1}")).collect();
    put(out, format!("τ_ext  {} N·m", ext.join(" ")), None)?;
    put(out, String::new(), None)?;
    put(out, format!("loop   {}", client::loop_text(l)), None)?;
    Ok(r)
}

/// `edan status --watch`.
pub fn watch(c: &Client) -> Result<ExitCode> {
    let st = services::subscriber::<RobotState>(&c.node, &c.ns, topic::STATE).map_err(|e| anyhow!("{e}"))?;
    let lp = services::subscriber::<LoopStats>(&c.node, &c.ns, topic::LOOP).map_err(|e| anyhow!("{e}"))?;
    let _screen = Screen::enter()?;
    let (mut s, mut l) = (RobotState::default(), LoopStats::default());
    let mut last_seen = Instant::now();
    loop {
        while let Ok(Some(x)) = st.receive() {
            s = *x.payload();
            last_seen = Instant::now();
        }
        while let Ok(Some(x)) = lp.receive() {
            l = *x.payload();
        }
        let mut out = stdout();
        let r = draw_state(&mut out, 0, &s, &l, &c.ns)?;
        let stale = last_seen.elapsed() > Duration::from_secs(1);
        line(
            &mut out,
            r + 1,
            if stale { "no state from the daemon for > 1 s" } else { "q: quit" },
            if stale { Some(Color::Yellow) } else { None },
        )?;
        out.flush()?;
        if event::poll(Duration::from_millis(100))? {
            if let TermEvent::Key(k) = event::read()? {
                if quit_key(&k) {
                    return Ok(ExitCode::SUCCESS);
                }
            }
        }
    }
}

const KEYMAP: &str = " w / s   axis 1 + / −   (arm: forward/back · chair: forward/back)
 a / d   axis 2 + / −   (arm: left/right   · chair: turn left/right)
 r / f   axis 3 + / −   (arm: up/down)
 space   all axes zero          1..9   speed 10 %..90 %
 h       head-switch press      m      next mode
 e       emergency stop         x      reset
 q       quit   (teleop publishes at 50 Hz; the daemon zeroes the input 200 ms after the last message)";

/// `edan teleop`: the interactive keyboard teleop.
pub fn teleop(c: &Client) -> Result<ExitCode> {
    let out_pub = match TeleopOut::new(c) {
        Ok(o) => o,
        Err(e) if e.is::<crate::client::TeleopRefused>() => {
            eprintln!("error: {e}");
            return Ok(ExitCode::from(crate::client::REJECTED));
        }
        Err(e) => return Err(e),
    };
    let st = services::subscriber::<RobotState>(&c.node, &c.ns, topic::STATE).map_err(|e| anyhow!("{e}"))?;
    let lp = services::subscriber::<LoopStats>(&c.node, &c.ns, topic::LOOP).map_err(|e| anyhow!("{e}"))?;
    let _screen = Screen::enter()?;
    let mut l = LoopStats::default();
    let mut axes = [0.0f64; 3];
    let mut speed = 0.5;
    let mut s = RobotState::default();
    let mut msg = String::new();
    loop {
        while let Ok(Some(x)) = st.receive() {
            s = *x.payload();
        }
        while let Ok(Some(x)) = lp.receive() {
            l = *x.payload();
        }
        out_pub.send(axes);
        let mut out = stdout();
        line(&mut out, 0, &format!("edan teleop · namespace '{}'", c.ns).bold().to_string(), Some(Color::Cyan))?;
        for (i, l) in KEYMAP.lines().enumerate() {
            line(&mut out, 2 + i as u16, l, None)?;
        }
        let r = 3 + KEYMAP.lines().count() as u16;
        line(
            &mut out,
            r,
            &format!("axes [{:+.2} {:+.2} {:+.2}]   speed {:.0} %", axes[0], axes[1], axes[2], speed * 100.0),
            Some(Color::Green),
        )?;
        line(&mut out, r + 1, &msg, Some(Color::Yellow))?;
        draw_state(&mut out, r + 3, &s, &l, &c.ns)?;
        out.flush()?;
        if !event::poll(Duration::from_millis(20))? {
            continue;
        }
        let TermEvent::Key(k) = event::read()? else { continue };
        if quit_key(&k) {
            out_pub.send([0.0; 3]);
            return Ok(ExitCode::SUCCESS);
        }
        let request = |e: Event, what: &str| match c.request(e) {
            Ok(r) if r.accepted == 1 => format!("{what}: accepted at tick {}", r.tick),
            Ok(r) => format!("{what}: rejected: {}", r.reason()),
            Err(e) => format!("{what}: {e}"),
        };
        match k.code {
            KeyCode::Char('w') => axes[0] = speed,
            KeyCode::Char('s') => axes[0] = -speed,
            KeyCode::Char('a') => axes[1] = speed,
            KeyCode::Char('d') => axes[1] = -speed,
            KeyCode::Char('r') => axes[2] = speed,
            KeyCode::Char('f') => axes[2] = -speed,
            KeyCode::Char(' ') => axes = [0.0; 3],
            KeyCode::Char(d @ '1'..='9') => speed = (d as u8 - b'0') as f64 / 10.0,
            KeyCode::Char('h') => msg = request(Event::new(EventKind::HeadSwitch, 0), "head switch"),
            KeyCode::Char('e') => {
                axes = [0.0; 3];
                msg = request(Event::new(EventKind::Estop, 0), "estop");
            }
            KeyCode::Char('x') => msg = request(Event::new(EventKind::Reset, 0), "reset"),
            KeyCode::Char('m') => {
                let next = Mode::from_u8((s.mode + 1) % Mode::ALL.len() as u8).unwrap_or(Mode::Hold);
                msg = request(Event::new(EventKind::SetMode, next as u8), &format!("mode {}", next.name()));
            }
            _ => {}
        }
    }
}
