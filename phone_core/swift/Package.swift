// swift-tools-version:5.9
// The Rendezvous phone core for Swift apps: a thin wrapper (RendezvousPhoneCore) over the core's C ABI
// (CRendezvousPhoneCore: ../include/rendezvous_phone_core.h through a module map that links
// librendezvous_phone_core, built by cargo). Written against the header, never built: see README.md.
import PackageDescription

let package = Package(
    name: "RendezvousPhoneCore",
    platforms: [.iOS(.v15), .macOS(.v12)],
    products: [
        .library(name: "RendezvousPhoneCore", targets: ["RendezvousPhoneCore"]),
    ],
    targets: [
        // The header and the library found on the linker's path; an iOS app uses a binary target of the
        // xcframework under the same name instead (README.md, "Building for iOS").
        .systemLibrary(name: "CRendezvousPhoneCore", path: "Sources/CRendezvousPhoneCore"),
        .target(name: "RendezvousPhoneCore", dependencies: ["CRendezvousPhoneCore"]),
    ]
)
