//! Memory of the board binaries: static RAM, stack high-water mark and flash, from their ELFs.
//!
//! Sections are classed by where they live, not by name: an allocated section inside the RAM
//! region (mps2-an386: 0x2000_0000, 4 MiB; STM32F446RE: 0x2000_0000, 128 KiB) is static RAM
//! (.data, .bss, .uninit); one in the flash region (mps2-an386: 0x0, 4 MiB; STM32F446RE:
//! 0x0800_0000, 512 KiB) is flash (.vector_table, .text, .rodata). A RAM section with contents
//! (.data) also costs flash, for its initial image. The `.sim` section holds the simulator
//! that closes the loop on the QEMU board (`firmware/qemu/memory.x`): it is reported but is
//! not the firmware's, so it is outside the RAM budget.
//!
//! The STM32F4 board (`firmware/stm32f4`) is held to the same budgets. Its stack cannot be
//! measured without running the robot, so its RAM is its own statics plus the QEMU board's
//! stack high-water mark for the same control loop (the board prints its own high-water
//! mark over RTT at the end of every attempt).

use crate::budget::{
    FLASH_HARD_BYTES, FLASH_TARGET_BYTES, RAM_HARD_BYTES, RAM_TARGET_BYTES, verdict,
};
use crate::qemu::BoardRun;
use object::{Object, ObjectSection, SectionFlags, SectionKind};
use std::ops::Range;
use std::path::Path;

/// Where a board's flash and RAM are (its `memory.x`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Regions {
    /// The flash region.
    pub flash: Range<u64>,
    /// The RAM region.
    pub ram: Range<u64>,
}

/// `firmware/qemu/memory.x`: mps2-an386, 4 MiB of code memory at 0, 4 MiB of RAM.
pub const QEMU: Regions =
    Regions { flash: 0x0000_0000..0x0040_0000, ram: 0x2000_0000..0x2040_0000 };
/// `firmware/stm32f4/memory.x`: STM32F446RE, 512 KiB of flash, 128 KiB of SRAM.
pub const STM32F4: Regions =
    Regions { flash: 0x0800_0000..0x0808_0000, ram: 0x2000_0000..0x2002_0000 };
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

/// Adds up `sections` of a board with `regions` into RAM and flash.
pub fn classify(sections: &[Section], regions: &Regions) -> Sizes {
    let mut sizes = Sizes::default();
    for s in sections {
        if s.name == SIM_SECTION {
            sizes.simulator += s.size;
        } else if regions.ram.contains(&s.address) {
            sizes.static_ram += s.size;
            if s.has_contents {
                sizes.flash += s.size;
            }
        } else if regions.flash.contains(&s.address) {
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

/// `cargo xtask size`: prints the sections and the totals against the budgets, for the QEMU
/// board and the STM32F4 board; fails past a hard limit. QEMU's RAM is the board run's
/// (static, without the simulator's `.sim`, plus the measured stack); its flash is the
/// firmware image's (`image`: the firmware and its drivers without the simulator,
/// [`crate::cross::FIRMWARE_BIN`]), as the board image's flash holds the simulator's code too
/// (reported, not budgeted, like its RAM). The STM32F4 board's (`stm32f4`) are its whole
/// image's, with the QEMU run's stack.
pub fn check_memory(run: &BoardRun, image: &Path, stm32f4: &Path) -> Result<(), String> {
    let stack = run.stack_used_bytes.ok_or("the board printed no `stack` record")?;
    let mut over = check_qemu(run, stack, image)?;
    over.extend(check_stm32f4(stm32f4, stack)?);
    if over.is_empty() {
        Ok(())
    } else {
        Err(format!("over the memory budget: {}", over.join("; ")))
    }
}

/// Prints the sections of `elf` under a heading; its sizes in `regions`.
fn print_sections(elf: &Path, what: &str, regions: &Regions) -> Result<Sizes, String> {
    let sections = sections(elf)?;
    println!("==> size of {what} {}", elf.display());
    for s in &sections {
        println!("    {:<16} {:#010x} {:>8} bytes", s.name, s.address, s.size);
    }
    Ok(classify(&sections, regions))
}

/// The QEMU board's report (RAM of the run with `stack`, flash of `image`); what is over.
fn check_qemu(run: &BoardRun, stack: u64, image: &Path) -> Result<Vec<String>, String> {
    let sizes = print_sections(&run.elf, "the QEMU board", &QEMU)?;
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
    let firmware = classify(&sections(image)?, &QEMU).flash;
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
    Ok(over_budget("QEMU board", ram, firmware))
}

/// The STM32F4 board's report: its image's statics and flash, and the QEMU run's `stack`;
/// what is over.
fn check_stm32f4(elf: &Path, stack: u64) -> Result<Vec<String>, String> {
    let sizes = print_sections(elf, "the STM32F4 board (STM32F446RE)", &STM32F4)?;
    let ram = sizes.static_ram + stack;
    println!(
        "    RAM   {} static (.data + .bss) + {stack} stack = {ram} bytes ({:.1} KiB) vs \
         target {} KiB, budget {} KiB: {}",
        sizes.static_ram,
        ram as f64 / 1024.0,
        RAM_TARGET_BYTES / 1024,
        RAM_HARD_BYTES / 1024,
        verdict(ram, RAM_TARGET_BYTES, RAM_HARD_BYTES)
    );
    println!(
        "          (the stack is the QEMU board's high-water mark for the same control loop: \
         it cannot be measured without running the robot, which prints its own over RTT)"
    );
    println!(
        "    flash {} bytes ({:.1} KiB) of the whole image vs target {} KiB, budget {} KiB: {}",
        sizes.flash,
        sizes.flash as f64 / 1024.0,
        FLASH_TARGET_BYTES / 1024,
        FLASH_HARD_BYTES / 1024,
        verdict(sizes.flash, FLASH_TARGET_BYTES, FLASH_HARD_BYTES)
    );
    Ok(over_budget("STM32F4 board", ram, sizes.flash))
}

/// What of `ram` (with the stack) and `flash` is over its hard limit, for `board`.
fn over_budget(board: &str, ram: u64, flash: u64) -> Vec<String> {
    let mut over = Vec::new();
    if ram > RAM_HARD_BYTES {
        over.push(format!("{board}: RAM + stack {ram} bytes > {RAM_HARD_BYTES}"));
    }
    if flash > FLASH_HARD_BYTES {
        over.push(format!("{board}: flash {flash} bytes > {FLASH_HARD_BYTES}"));
    }
    over
}

#[cfg(test)]
mod tests {
    use super::*;

    fn section(name: &str, address: u64, size: u64, has_contents: bool) -> Section {
        Section { name: name.into(), address, size, has_contents }
    }

    #[test]
    fn ram_and_flash_are_classed_by_address() {
        let sizes = classify(
            &[
                section(".vector_table", 0x0, 0x400, true),
                section(".text", 0x400, 10_000, true),
                section(".rodata", 0x2b10, 2_000, true),
                section(".data", 0x2000_0000, 64, true),
                section(".bss", 0x2000_0040, 1_000, false),
                section(".uninit", 0x2000_0428, 200, false),
                section(".sim", 0x2000_04f0, 9_000, false),
            ],
            &QEMU,
        );
        assert_eq!(sizes.static_ram, 64 + 1_000 + 200);
        assert_eq!(sizes.simulator, 9_000);
        assert_eq!(sizes.flash, 0x400 + 10_000 + 2_000 + 64);
    }

    #[test]
    fn the_stm32f4_flash_is_at_0x0800_0000_and_debug_sections_count_nowhere() {
        let sections = [
            section(".vector_table", 0x0800_0000, 0x1c4, true),
            section(".text", 0x0800_01c4, 100_000, true),
            section(".rodata", 0x0801_88e4, 8_000, true),
            section(".data", 0x2000_0000, 48, true),
            section(".bss", 0x2000_0030, 58_000, false),
            section(".debug_info", 0x0, 900_000, true),
        ];
        let sizes = classify(&sections, &STM32F4);
        assert_eq!(sizes.static_ram, 48 + 58_000);
        assert_eq!(sizes.flash, 0x1c4 + 100_000 + 8_000 + 48);
        // The QEMU board's flash starts at 0: the same sections classed there are wrong.
        assert_ne!(classify(&sections, &QEMU), sizes);
    }

    #[test]
    fn over_budget_names_the_board_and_the_limit() {
        assert!(over_budget("b", RAM_HARD_BYTES, FLASH_HARD_BYTES).is_empty());
        let over = over_budget("STM32F4 board", RAM_HARD_BYTES + 1, FLASH_HARD_BYTES + 1);
        assert_eq!(over.len(), 2);
        assert!(over[0].starts_with("STM32F4 board: RAM + stack"));
        assert!(over[1].starts_with("STM32F4 board: flash"));
    }

    #[test]
    fn sizes_of_this_binary_parse() {
        // xtask's own (host) executable is an ELF on Linux: the parser must read it.
        let me = std::env::current_exe().unwrap();
        let sections = sections(&me).unwrap();
        assert!(sections.iter().any(|s| s.name == ".text" && s.size > 0));
    }
}
