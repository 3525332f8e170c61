//! The `pearl` command line.
fn main() {
    println!("pearl");
}
