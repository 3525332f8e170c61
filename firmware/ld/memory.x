/* build.rs copies this into OUT_DIR (it is kept out of the crate root, where the linker
   would find it before the copy; the Pinball build gets 256K of RAM, mps2-an386 only).
   Runs on both QEMU machines: mps2-an386 (Cortex-M4F, 4 MiB of each) and microbit
   (nRF51, Cortex-M0: 256 KiB flash, 16 KiB RAM). */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 256K
  RAM   : ORIGIN = 0x20000000, LENGTH = 16K
}
