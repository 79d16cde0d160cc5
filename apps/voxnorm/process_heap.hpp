// The CLI's heap, prepared for few page faults.
//
// A process run on one model touches a few MB of fresh heap (per-voxel arrays of 0.1–0.5 MB
// each: estimates, normals, targets). Each fresh 4 KiB page is a page fault, and on the project's
// virtual machine a fault costs about 11 µs (measured in session 15: 2,000 faults in 23 ms,
// against 0.35 ms for 8 MiB of transparent huge pages): `voxnorm normals` on ta_omcv took about
// 830 faults against 370 for `voxnorm convert`. Here, before anything else runs, the heap is set
// up so that those arrays come from transparent huge pages (2 MiB, one fault each), which the
// kernel gives to memory marked MADV_HUGEPAGE in its default "madvise" mode. Elsewhere (another C
// library, THP off) nothing changes. Only the CLI does this: a program that embeds the library
// owns its heap.
#pragma once

namespace voxnorm::cli {

// Call first in main, before threads start. The heap may hold up to 32 MiB more address space
// (not memory: pages are committed when touched, then 2 MiB at a time).
void prepare_process_heap();

}  // namespace voxnorm::cli
