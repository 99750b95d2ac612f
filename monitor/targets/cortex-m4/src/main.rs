//! The roaguard monitor on an emulated flight computer: a Cortex-M4F (QEMU `mps2-an386`,
//! single-precision FPU, no operating system).
//!
//! 1. Replays the recorded trajectories of the host (`tests/fixtures/replay-*.bin`, made by
//!    the `replay_fixtures` host test from the HIL scenarios) through certificates made by
//!    `roaguard certify`, and requires every f64 and f32 verdict to equal the host's.
//!    The same replays run again with V as generated code (`roaguard codegen`, made by
//!    build.rs), which must give the same verdicts.
//! 2. Measures instructions per check (f32 on the FPU, f64 in software), with the monitor's
//!    own loop and with generated code, with SysTick under `-icount shift=0`, calibrated
//!    against a block of a known number of instructions.
//! 3. Reports the stack high-water mark (the stack is painted at start).
//!
//! Exits through semihosting: code 0 when every verdict matched, 1 otherwise.
#![no_std]
#![no_main]
// Test firmware: index loops over small fixed arrays read more plainly here.
#![allow(clippy::needless_range_loop)]

use core::panic::PanicInfo;
use cortex_m::peripheral::{syst::SystClkSource, SYST};
use cortex_m_rt::{entry, exception, ExceptionFrame};
use cortex_m_semihosting::{debug, hprintln};
use roaguard_monitor::{CompiledV, Monitor};
use roaguard_shared::{decode, decode_into, graded_lex_count, Certificate};

// Each certificate (bytes written by build.rs: a committed fixture) with its V as
// generated code.
roaguard_monitor::include_compiled!(
    sp_quartic,
    sp_sextic,
    long_quadratic,
    long_quartic,
    f18_quadratic,
    long_sextic,
    f18_quartic
);
const F18_2: &[u8] = f18_quadratic::CERT;
const R_SP4: &[u8] = include_bytes!("../../../../tests/fixtures/replay-gtm-sp-cubic-deg4.bin");
const R_LONG2: &[u8] = include_bytes!("../../../../tests/fixtures/replay-gtm-long-deg2.bin");
const R_F18_2: &[u8] = include_bytes!("../../../../tests/fixtures/replay-f18-baseline-deg2.bin");

const STACK_PAINT: u32 = 0xC0FF_EE00;

extern "C" {
    static mut __sheap: u32;
    static _stack_start: u32;
}

#[panic_handler]
fn panic(info: &PanicInfo) -> ! {
    hprintln!("PANIC: {}", info);
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}

#[exception]
unsafe fn HardFault(_frame: &ExceptionFrame) -> ! {
    hprintln!("HARD FAULT");
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

/// Replays one recorded file through the monitor, loaded pinned to the model fingerprint
/// and certificate digest `pin` the host computed, with V as generated code when
/// `compiled` is given; returns (frames, mismatches).
fn replay(
    name: &str,
    cert: &[u8],
    pin: (u64, u64),
    data: &[u8],
    compiled: Option<CompiledV>,
) -> (usize, usize) {
    let loaded = Monitor::load_pinned(cert, pin.0, pin.1)
        .map_err(|_| ())
        .and_then(|m| match compiled {
            Some(c) => m.with_compiled(c).map_err(|_| ()),
            None => Ok(m),
        });
    let Ok(m) = loaded else {
        hprintln!("{}: certificate does not load", name);
        return (0, 1);
    };
    let (Some(n), Some(frames)) = (u32_at(data, 4), u32_at(data, 8)) else {
        return (0, 1);
    };
    let (n, frames) = (n as usize, frames as usize);
    if data.get(0..4) != Some(b"RPLY") || n != m.dim() || n > 8 {
        hprintln!("{}: replay header does not match the certificate", name);
        return (0, 1);
    }
    let mut bad = 0;
    let rec = 8 * n + 2;
    for f in 0..frames {
        let Some(r) = data.get(12 + f * rec..12 + (f + 1) * rec) else {
            return (f, bad + 1);
        };
        let mut x = [0.0f64; 8];
        let mut x32 = [0.0f32; 8];
        for i in 0..n {
            x[i] = f64::from_le_bytes(r[8 * i..8 * i + 8].try_into().unwrap_or([0; 8]));
            x32[i] = x[i] as f32;
        }
        let v64 = m.check(&x[..n]).verdict.code();
        let v32 = m.check_f32(&x32[..n]).verdict.code();
        if v64 != r[8 * n] || v32 != r[8 * n + 1] {
            if bad < 5 {
                hprintln!(
                    "{}: frame {} verdicts f64 {} f32 {} (host {} {})",
                    name,
                    f,
                    v64,
                    v32,
                    r[8 * n],
                    r[8 * n + 1]
                );
            }
            bad += 1;
        }
    }
    (frames, bad)
}

/// Exactly 2000 `nop` instructions (out of line, so no literal pool is pushed out of range).
#[inline(never)]
fn nops_2000() {
    // SAFETY: `nop` has no effect.
    unsafe { core::arch::asm!(".rept 2000", "nop", ".endr", options(nomem, nostack)) };
}

/// SysTick ticks taken by `f` (SysTick counts down from its reload value).
fn ticks(syst: &mut SYST, mut f: impl FnMut()) -> u32 {
    syst.clear_current();
    let start = SYST::get_current();
    f();
    let end = SYST::get_current();
    start.wrapping_sub(end) & 0x00FF_FFFF
}

/// Emulated instructions per SysTick tick, from a block of 4000 `nop`s (plus the loop's
/// few instructions, which the 4000 dwarf).
fn instructions_per_tick(syst: &mut SYST) -> f32 {
    let t = ticks(syst, nops_2000);
    2000.0 / t.max(1) as f32
}

fn state_in_box(m: &Monitor, c: &roaguard_shared::Certificate) -> [f64; 8] {
    let mut x = [0.0; 8];
    for i in 0..m.dim() {
        x[i] = c.trim[i] + 0.1 * (c.validity_hi[i] - c.trim[i]);
    }
    x
}

/// Instructions of one check (f32, f64) of `m` at a state inside the box.
fn instructions(syst: &mut SYST, ipt: f32, m: &Monitor, c: &Certificate) -> (f32, f32) {
    let x = state_in_box(m, c);
    let n = m.dim();
    let mut x32 = [0.0f32; 8];
    for i in 0..n {
        x32[i] = x[i] as f32;
    }
    const K: u32 = 200;
    let mut sink = 0.0;
    let empty = ticks(syst, || {
        for _ in 0..K {
            sink += core::hint::black_box(0.0);
        }
    });
    let t64 = ticks(syst, || {
        for _ in 0..K {
            sink += m.check(core::hint::black_box(&x[..n])).v_ratio;
        }
    });
    let t32 = ticks(syst, || {
        for _ in 0..K {
            sink += m.check_f32(core::hint::black_box(&x32[..n])).v_ratio;
        }
    });
    core::hint::black_box(sink);
    let per = |t: u32| (t.saturating_sub(empty)) as f32 * ipt / K as f32;
    (per(t32), per(t64))
}

/// One row of the table: the monitor's loop and generated code, f32 and f64.
fn measure(syst: &mut SYST, ipt: f32, name: &str, cert: &[u8], compiled: CompiledV) {
    let (Ok(c), Ok(m)) = (decode(cert), Monitor::load_unverified(cert)) else {
        hprintln!("{}: certificate does not load", name);
        return;
    };
    let (loop32, loop64) = instructions(syst, ipt, &m, &c);
    let Ok(fast) = m.with_compiled(compiled) else {
        hprintln!("{}: generated code refused", name);
        return;
    };
    let (gen32, gen64) = instructions(syst, ipt, &fast, &c);
    hprintln!(
        "| {} | {} | {:.0} | {:.0} | {:.0} | {:.0} |",
        name,
        graded_lex_count(c.dim(), 0, c.v_degree_hi as u32).unwrap_or(0),
        loop32,
        gen32,
        loop64,
        gen64
    );
}

fn paint_stack() {
    let sp = cortex_m::register::msp::read() as usize;
    let bottom = core::ptr::addr_of_mut!(__sheap) as usize;
    let mut p = bottom;
    while p + 512 < sp {
        unsafe { core::ptr::write_volatile(p as *mut u32, STACK_PAINT) };
        p += 4;
    }
}

fn stack_high_water() -> usize {
    let bottom = core::ptr::addr_of_mut!(__sheap) as usize;
    let top = core::ptr::addr_of!(_stack_start) as usize;
    let mut p = bottom;
    while p < top && unsafe { core::ptr::read_volatile(p as *const u32) } == STACK_PAINT {
        p += 4;
    }
    top - p
}

/// Peak stack of `f` alone (the stack below the caller is painted first).
#[inline(never)]
fn stack_of(f: impl FnOnce()) -> usize {
    paint_stack();
    let before = stack_high_water();
    f();
    stack_high_water().saturating_sub(before)
}

#[entry]
fn main() -> ! {
    // Stack of one load and of one check of the largest real certificate, each alone.
    let load_stack = stack_of(|| {
        core::hint::black_box(Monitor::load_unverified(core::hint::black_box(F18_2)).is_ok());
    });
    let pinned_stack = stack_of(|| {
        core::hint::black_box(
            Monitor::load_pinned(
                core::hint::black_box(F18_2),
                f18_quadratic::MODEL_FINGERPRINT,
                f18_quadratic::CERT_DIGEST,
            )
            .is_ok(),
        );
    });
    let mut cert = Certificate::empty();
    let decode_stack = stack_of(|| {
        core::hint::black_box(decode_into(core::hint::black_box(F18_2), &mut cert).is_ok());
    });
    let m = Monitor::load_unverified(F18_2).ok();
    let x = [0.0f32; 7];
    let check_stack = stack_of(|| {
        if let Some(m) = &m {
            core::hint::black_box(m.check_f32(core::hint::black_box(&x)));
        }
    });
    let check64_stack = stack_of(|| {
        if let Some(m) = &m {
            core::hint::black_box(m.check(core::hint::black_box(&[0.0f64; 7])));
        }
    });
    paint_stack();
    let mut cp = cortex_m::Peripherals::take().unwrap();
    cp.SYST.set_clock_source(SystClkSource::Core);
    cp.SYST.set_reload(0x00FF_FFFF);
    cp.SYST.clear_current();
    cp.SYST.enable_counter();

    let mut total = 0;
    let mut bad = 0;
    let replays = [
        (
            "gtm-sp-cubic quartic",
            sp_quartic::CERT,
            (sp_quartic::MODEL_FINGERPRINT, sp_quartic::CERT_DIGEST),
            R_SP4,
            sp_quartic::COMPILED,
        ),
        (
            "gtm-long quadratic",
            long_quadratic::CERT,
            (
                long_quadratic::MODEL_FINGERPRINT,
                long_quadratic::CERT_DIGEST,
            ),
            R_LONG2,
            long_quadratic::COMPILED,
        ),
        (
            "f18 quadratic",
            F18_2,
            (f18_quadratic::MODEL_FINGERPRINT, f18_quadratic::CERT_DIGEST),
            R_F18_2,
            f18_quadratic::COMPILED,
        ),
    ];
    for (name, cert, pin, data, compiled) in replays {
        // A wrong digest is refused on the target as on the host.
        if Monitor::load_pinned(cert, pin.0, pin.1 ^ 1).is_ok() {
            hprintln!("{}: loaded with a wrong certificate digest", name);
            bad += 1;
        }
        for (how, c) in [("monitor loop", None), ("generated V", Some(compiled))] {
            let (f, b) = replay(name, cert, pin, data, c);
            hprintln!(
                "replay {} ({}): {} frames, {} mismatches (f64 and f32)",
                name,
                how,
                f,
                b
            );
            total += f;
            bad += b;
        }
    }

    let ipt = instructions_per_tick(&mut cp.SYST);
    hprintln!("SysTick calibration: {:.2} instructions per tick", ipt);
    hprintln!("| certificate | monomials | f32 loop | f32 generated | f64 loop | f64 generated |");
    hprintln!("|---|---|---|---|---|---|");
    let rows = [
        (
            "gtm-sp-cubic quartic",
            sp_quartic::CERT,
            sp_quartic::COMPILED,
        ),
        ("gtm-sp-cubic sextic", sp_sextic::CERT, sp_sextic::COMPILED),
        (
            "gtm-long quadratic",
            long_quadratic::CERT,
            long_quadratic::COMPILED,
        ),
        (
            "gtm-long quartic",
            long_quartic::CERT,
            long_quartic::COMPILED,
        ),
        ("f18 quadratic", F18_2, f18_quadratic::COMPILED),
        ("gtm-long sextic", long_sextic::CERT, long_sextic::COMPILED),
        ("f18 quartic", f18_quartic::CERT, f18_quartic::COMPILED),
    ];
    for (name, cert, compiled) in rows {
        measure(&mut cp.SYST, ipt, name, cert, compiled);
    }
    hprintln!(
        "size_of::<Monitor>() = {} bytes; stack touched (f18 quadratic): decode {} bytes, load {} bytes, pinned load {} bytes, check f32 {} bytes, check f64 {} bytes; whole firmware high-water {} bytes",
        core::mem::size_of::<Monitor>(),
        decode_stack,
        load_stack,
        pinned_stack,
        check_stack,
        check64_stack,
        stack_high_water()
    );
    if bad == 0 && total > 0 {
        hprintln!("PASS: {} frames, every verdict equals the host's", total);
        debug::exit(debug::EXIT_SUCCESS);
    } else {
        hprintln!("FAIL: {} of {} frames differ", bad, total);
        debug::exit(debug::EXIT_FAILURE);
    }
    loop {
        cortex_m::asm::wfi();
    }
}
