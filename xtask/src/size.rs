//! Memory of the board binary: static RAM, stack high-water mark and flash, from its ELF.
//!
//! Sections are classed by where they live, not by name: an allocated section inside the RAM
//! region (mps2-an386: 0x2000_0000, 4 MiB) is static RAM (.data, .bss, .uninit); one in the
//! flash region (0x0, 4 MiB) is flash (.vector_table, .text, .rodata). A RAM section with
//! contents (.data) also costs flash, for its initial image. The `.sim` section holds the
//! simulator that closes the loop on the board (`firmware/qemu/memory.x`): it is reported but
//! is not the firmware's, so it is outside the RAM budget.

use crate::budget::{
    FLASH_HARD_BYTES, FLASH_TARGET_BYTES, RAM_HARD_BYTES, RAM_TARGET_BYTES, verdict,
};
use crate::qemu::BoardRun;
use object::{Object, ObjectSection, SectionFlags, SectionKind};
use std::ops::Range;
use std::path::Path;

/// The flash region of `firmware/qemu/memory.x`.
const FLASH: Range<u64> = 0x0000_0000..0x0040_0000;
/// The RAM region of `firmware/qemu/memory.x`.
const RAM: Range<u64> = 0x2000_0000..0x2040_0000;
/// ELF `SHF_ALLOC`: the section occupies memory at run time.
const SHF_ALLOC: u64 = 0x2;

/// One allocated section.
#[derive(Clone, Debug, PartialEq)]
pub struct Section {
    /// Its name (`.text`, `.bss`, ...).
    pub name: String,
    /// Its run-time address.
    pub address: u64,
    /// Its size, bytes.
    pub size: u64,
    /// It has contents in the file (not `.bss`-like).
    pub has_contents: bool,
}

/// Static memory of a binary, bytes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Sizes {
    /// Static RAM: .data + .bss (+ .uninit).
    pub static_ram: u64,
    /// Flash: code, read-only data and the .data image.
    pub flash: u64,
    /// The simulator's RAM (`.sim`): reported, not budgeted.
    pub simulator: u64,
}

/// The section the board puts the simulator's world and devices in.
const SIM_SECTION: &str = ".sim";

/// Adds up `sections` into RAM and flash.
pub fn classify(sections: &[Section]) -> Sizes {
    let mut sizes = Sizes::default();
    for s in sections {
        if s.name == SIM_SECTION {
            sizes.simulator += s.size;
        } else if RAM.contains(&s.address) {
            sizes.static_ram += s.size;
            if s.has_contents {
                sizes.flash += s.size;
            }
        } else if FLASH.contains(&s.address) {
            sizes.flash += s.size;
        }
    }
    sizes
}

/// The allocated sections of the ELF at `elf`.
pub fn sections(elf: &Path) -> Result<Vec<Section>, String> {
    let data = std::fs::read(elf).map_err(|e| format!("cannot read {}: {e}", elf.display()))?;
    let file = object::File::parse(&*data)
        .map_err(|e| format!("{} is not an ELF file: {e}", elf.display()))?;
    let mut out = Vec::new();
    for section in file.sections() {
        let alloc = matches!(section.flags(), SectionFlags::Elf { sh_flags, .. } if sh_flags.0 & SHF_ALLOC != 0);
        if !alloc || section.size() == 0 {
            continue;
        }
        out.push(Section {
            name: section.name().unwrap_or("?").to_string(),
            address: section.address(),
            size: section.size(),
            has_contents: section.kind() != SectionKind::UninitializedData
                && section.kind() != SectionKind::UninitializedTls,
        });
    }
    Ok(out)
}

/// `cargo xtask size`: prints the sections and the totals against the budgets; fails past a
/// hard limit. RAM is the board run's (static, without the simulator's `.sim`, plus the
/// measured stack); flash is the firmware image's (`image`: the firmware and its drivers
/// without the simulator, [`crate::cross::FIRMWARE_BIN`]), as the board image's flash holds
/// the simulator's code too (reported, not budgeted, like its RAM).
pub fn check_memory(run: &BoardRun, image: &Path) -> Result<(), String> {
    let sections = sections(&run.elf)?;
    println!("==> size of {}", run.elf.display());
    for s in &sections {
        println!("    {:<16} {:#010x} {:>8} bytes", s.name, s.address, s.size);
    }
    let sizes = classify(&sections);
    let stack = run.stack_used_bytes.ok_or("the board printed no `stack` record")?;
    let ram = sizes.static_ram + stack;
    if let Some(cycles) = run.stack_run_bytes.filter(|c| *c < stack) {
        println!(
            "    stack: {stack} bytes at start-up (values built on the stack before they move to \
             their statics), {cycles} in the control cycles ({:.1} KiB RAM + stack then)",
            (sizes.static_ram + cycles) as f64 / 1024.0
        );
    }
    println!(
        "    RAM   {} static + {stack} stack = {ram} bytes ({:.1} KiB) vs target {} KiB, \
         budget {} KiB: {}",
        sizes.static_ram,
        ram as f64 / 1024.0,
        RAM_TARGET_BYTES / 1024,
        RAM_HARD_BYTES / 1024,
        verdict(ram, RAM_TARGET_BYTES, RAM_HARD_BYTES)
    );
    let firmware = classify(&crate::size::sections(image)?).flash;
    println!(
        "    flash {firmware} bytes ({:.1} KiB) of the firmware image {} vs target {} KiB, \
         budget {} KiB: {}",
        firmware as f64 / 1024.0,
        image.display(),
        FLASH_TARGET_BYTES / 1024,
        FLASH_HARD_BYTES / 1024,
        verdict(firmware, FLASH_TARGET_BYTES, FLASH_HARD_BYTES)
    );
    println!(
        "    board image flash {} bytes ({:.1} KiB; the firmware with the simulator and \
         semihosting, not budgeted)",
        sizes.flash,
        sizes.flash as f64 / 1024.0
    );
    println!("    simulator (.sim, not the firmware's, not budgeted) {} bytes", sizes.simulator);
    let mut over = Vec::new();
    if ram > RAM_HARD_BYTES {
        over.push(format!("RAM + stack {ram} bytes > {RAM_HARD_BYTES}"));
    }
    if firmware > FLASH_HARD_BYTES {
        over.push(format!("firmware flash {firmware} bytes > {FLASH_HARD_BYTES}"));
    }
    if over.is_empty() {
        Ok(())
    } else {
        Err(format!("over the memory budget: {}", over.join("; ")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn section(name: &str, address: u64, size: u64, has_contents: bool) -> Section {
        Section { name: name.into(), address, size, has_contents }
    }

    #[test]
    fn ram_and_flash_are_classed_by_address() {
        let sizes = classify(&[
            section(".vector_table", 0x0, 0x400, true),
            section(".text", 0x400, 10_000, true),
            section(".rodata", 0x2b10, 2_000, true),
            section(".data", 0x2000_0000, 64, true),
            section(".bss", 0x2000_0040, 1_000, false),
            section(".uninit", 0x2000_0428, 200, false),
            section(".sim", 0x2000_04f0, 9_000, false),
        ]);
        assert_eq!(sizes.static_ram, 64 + 1_000 + 200);
        assert_eq!(sizes.simulator, 9_000);
        assert_eq!(sizes.flash, 0x400 + 10_000 + 2_000 + 64);
    }

    #[test]
    fn sizes_of_this_binary_parse() {
        // xtask's own (host) executable is an ELF on Linux: the parser must read it.
        let me = std::env::current_exe().unwrap();
        let sections = sections(&me).unwrap();
        assert!(sections.iter().any(|s| s.name == ".text" && s.size > 0));
    }
}
